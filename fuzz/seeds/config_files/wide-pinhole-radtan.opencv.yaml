%YAML:1.0
---
image_width: 1304
image_height: 1022
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 700., 0., 649., 0., 702., 512., 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -2.8000000000000003e-01, 8.0000000000000002e-02,
       5.9999999999999995e-04, -2.9999999999999997e-04,
       -1.0000000000000000e-02 ]
