# VO accuracy sequence for experiment1 (issue 5): two laps (~1.5 m, then ~3 m high) around the iron structure,
# the pole and the light stand at 1.2 m/s with rounded corners, closing back at the start. Clearance >= 0.5 m,
# speed and yaw rate are checked by stereo_odometry_trajectories_test.
speed: 1.2
yaw: motion
loop: true
waypoints:
  - [2.0, 0.9, 1.0]
  - [4.5, 0.9, 1.3]
  - [8.5, 0.6, 1.7]
  - [12.5, 1.0, 2.0]
  - [15.3, 1.6, 2.3]
  - [16.6, 3.6, 2.4]
  - [16.4, 6.2, 2.4]
  - [14.6, 8.4, 2.4]
  - [11.5, 9.6, 2.2]
  - [9.0, 7.6, 2.0]
  - [5.5, 6.9, 1.8]
  - [2.6, 5.6, 1.6]
  - [1.0, 3.7, 1.8]
  - [1.4, 1.6, 2.2]
  - [3.4, 0.3, 2.6]
  - [8.5, 0.5, 3.0]
  - [12.5, 0.6, 3.2]
  - [15.6, 1.2, 3.4]
  - [17.0, 3.5, 3.4]
  - [16.8, 6.4, 3.4]
  - [14.8, 8.8, 3.2]
  - [11.5, 10.0, 3.0]
  - [8.8, 7.8, 2.8]
  - [5.2, 7.2, 2.4]
  - [2.0, 5.8, 2.0]
  - [0.3, 3.8, 1.6]
  - [0.6, 1.8, 1.2]
