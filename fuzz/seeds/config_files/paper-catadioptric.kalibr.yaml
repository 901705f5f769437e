cam0:
  camera_model: omni
  intrinsics: [1, 303, 303, 652, 511]
  distortion_model: none
  distortion_coeffs: []
  resolution: [1304, 1022]
