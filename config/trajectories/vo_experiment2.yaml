# VO accuracy sequence for experiment2 (issue 5): two laps (low, then high) around the iron structure,
# between the plants, the trees, the pole and the light stand at 1.15 m/s with rounded corners, closing back at
# the start. Clearance >= 0.5 m, speed and yaw rate are checked by stereo_odometry_trajectories_test.
speed: 1.15
yaw: motion
loop: true
waypoints:
  - [1.9, 0.5, 1.2]
  - [4.0, 1.1, 1.5]
  - [7.5, 0.6, 2.0]
  - [10.8, 0.8, 2.4]
  - [13.0, 2.4, 2.6]
  - [14.0, 4.8, 2.7]
  - [13.6, 7.2, 2.8]
  - [11.5, 8.4, 2.7]
  - [9.2, 8.3, 2.6]
  - [7.0, 6.6, 2.2]
  - [4.6, 5.0, 2.0]
  - [2.0, 3.8, 1.8]
  - [0.6, 2.2, 2.0]
  - [1.2, 0.4, 2.3]
  - [3.4, -0.3, 2.8]
  - [8.0, -0.3, 3.2]
  - [11.2, 0.3, 3.5]
  - [13.6, 2.2, 3.7]
  - [14.6, 4.8, 3.8]
  - [14.1, 7.4, 3.8]
  - [11.8, 8.6, 3.6]
  - [9.3, 8.5, 3.4]
  - [6.8, 6.8, 3.0]
  - [4.4, 5.2, 2.6]
  - [1.8, 4.0, 2.0]
  - [0.3, 3.4, 1.7]
  - [-0.3, 2.1, 1.5]
  - [0.4, 0.9, 1.3]
