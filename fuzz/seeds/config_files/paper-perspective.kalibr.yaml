cam0:
  camera_model: pinhole
  intrinsics: [900, 900, 652, 511]
  distortion_model: none
  distortion_coeffs: []
  resolution: [1304, 1022]
