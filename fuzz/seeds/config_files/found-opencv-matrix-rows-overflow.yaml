%YAML:1.0
---
image_width: 1304
image_height: 1022
K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 360., 0., 652., 0., 360., 511., 0., 0., 1. ]
xi: 1.
D: !!opencv-matrix
   rows: %1
   cols: 4
   dt: d
   data: [ -2.0000000000000001e-01, 0000.0400000000001e-02,
       5.0000000000000001e-04, -2.9999999999999997e-04 ]
