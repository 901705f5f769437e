image_width: 1304
image_height: 1022
camera_name: vsphere
camera_matrix:
  rows: 3
  cols: 3
  data: [700, 0, 649, 0, 702, 512, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.28, 0.08, 0.0006, -0.0003, -0.01]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [700, 0, 649, 0, 0, 702, 512, 0, 0, 0, 1, 0]
