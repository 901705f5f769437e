cam0:
  camera_model: eucm
  intrinsics: [0.62, 1.1, 270, 270, 652, 511]
  distortion_model: none
  distortion_coeffs: []
  resolution: [1304, 1022]
