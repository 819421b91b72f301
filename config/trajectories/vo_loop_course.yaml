# VO accuracy sequence for loop_course (issue 5): the world's 180 m loop around the building block at 1.75 m/s
# (~100 s; the spline overshoots to ~2.1 m/s on the long sides), closing at the start. Clearance >= 0.5 m is checked by stereo_odometry_trajectories_test.
speed: 1.75
yaw: motion
loop: true
waypoints:
  - [0.0, 0.0, 2.0]
  - [30.0, -0.5, 2.0]
  - [58.0, 0.0, 2.0]
  - [60.0, 15.0, 2.2]
  - [58.0, 30.0, 2.0]
  - [30.0, 30.5, 2.0]
  - [2.0, 30.0, 2.0]
  - [-1.0, 15.0, 2.2]
