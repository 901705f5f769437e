%YAML:1.0
---
image_width: 1304
image_height: 1022
K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 290., 0., 652., 0., 290., 511., 0., 0., 1. ]
D: !!opencv-matrix
   rows: 1
   cols: 4
   dt: d
   data: [ 1.4999999999999999e-02, -4.0000000000000001e-03,
       8.0000000000000004e-04, -1.0000000000000000e-04 ]
