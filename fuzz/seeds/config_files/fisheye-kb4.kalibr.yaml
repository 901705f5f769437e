cam0:
  camera_model: pinhole
  intrinsics: [290, 290, 652, 511]
  distortion_model: equi
  distortion_coeffs: [0.015, -0.004, 0.0008, -0.0001]
  resolution: [1304, 1022]
