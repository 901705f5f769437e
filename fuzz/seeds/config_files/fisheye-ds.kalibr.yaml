cam0:
  camera_model: ds
  intrinsics: [-0.2, 0.59, 230, 230, 652, 511]
  distortion_model: none
  distortion_coeffs: []
  resolution: [1304, 1022]
