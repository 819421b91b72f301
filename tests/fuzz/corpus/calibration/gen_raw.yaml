width: 640
height: 480
fx: 500
fy: 500
cx: 319.5
cy: 239.5
baseline: 0.23
rectified: false
left:
  K: [1, 0, 0, 0, 1, 0, 0, 0, 1]
  D: [-0.28, 0.07, 0.0002, 2e-05]
  distortion_model: plumb_bob
  R: [1, 0, 0, 0, 1, 0, 0, 0, 1]
  P: [500, 0, 319.5, 0, 0, 500, 239.5, 0, 0, 0, 1, 0]
right:
  K: [1, 0, 0, 0, 1, 0, 0, 0, 1]
  D: [-0.28, 0.07, -0.0001, 0, 0.01]
  distortion_model: plumb_bob
  R: [1, 0, 0, 0, 1, 0, 0, 0, 1]
  P: [500, 0, 319.5, -115, 0, 500, 239.5, 0, 0, 0, 1, 0]
R_left_to_right: [1, 0, 0, 0, 1, 0, 0, 0, 1]
T_left_to_right: [-0.11, 0, 0]
