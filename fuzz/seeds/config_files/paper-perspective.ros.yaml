image_width: 1304
image_height: 1022
camera_name: vsphere
camera_matrix:
  rows: 3
  cols: 3
  data: [900, 0, 652, 0, 900, 511, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0, 0, 0, 0, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [900, 0, 652, 0, 0, 900, 511, 0, 0, 0, 1, 0]
