cam0:
  camera_model: omni
  intrinsics: [1, 360, 360, 652, 511]
  distortion_model: radtan
  distortion_coeffs: [-0.2, 0.04, 0.0005, -0.0003]
  resolution: [1304, 1022]
