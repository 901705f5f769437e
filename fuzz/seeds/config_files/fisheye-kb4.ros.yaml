image_width: 1304
image_height: 1022
camera_name: vsphere
camera_matrix:
  rows: 3
  cols: 3
  data: [290, 0, 652, 0, 290, 511, 0, 0, 1]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [0.015, -0.004, 0.0008, -0.0001]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [290, 0, 652, 0, 0, 290, 511, 0, 0, 0, 1, 0]
