# VO accuracy sequence for iron_tank (issue 5): two orbits (~1.5 m, then ~2.7 m high) of 5.5 m radius around
# the iron structure at 1.1 m/s, facing along the motion, closing back at the start. Clearance >= 0.5 m is
# checked by stereo_odometry_trajectories_test.
speed: 1.1
yaw: motion
loop: true
waypoints:
  - [0.0, 0.0, 1.2]
  - [2.0, -3.0, 1.4]
  - [5.0, -4.2, 1.5]
  - [8.5, -3.2, 1.7]
  - [10.5, 0.0, 1.8]
  - [10.3, 3.5, 2.0]
  - [7.5, 6.5, 2.1]
  - [3.5, 7.0, 2.2]
  - [0.2, 4.5, 2.3]
  - [-0.6, 1.2, 2.4]
  - [1.5, -2.6, 2.5]
  - [5.0, -4.4, 2.6]
  - [8.8, -3.4, 2.7]
  - [10.8, 0.2, 2.8]
  - [10.5, 3.8, 2.7]
  - [7.5, 6.8, 2.4]
  - [3.2, 7.1, 2.0]
  - [-0.2, 4.3, 1.6]
