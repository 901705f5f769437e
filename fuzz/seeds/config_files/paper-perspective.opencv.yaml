%YAML:1.0
---
image_width: 1304
image_height: 1022
K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 900., 0., 652., 0., 900., 511., 0., 0., 1. ]
xi: 0.
D: !!opencv-matrix
   rows: 1
   cols: 4
   dt: d
   data: [ 0., 0., 0., 0. ]
