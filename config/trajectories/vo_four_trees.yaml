# VO accuracy sequence for four_trees (issue 5): ~75 s at 1.0 m/s. Starts on the world's own path through
# the cluster, then circles it south, west and north and threads back through the middle the other way, so
# the four look-alike trees are seen from every side. Clearance >= 0.5 m is checked by
# stereo_odometry_trajectories_test.
speed: 1.0
yaw: motion
waypoints:
  - [0.0, 0.0, 1.2]
  - [3.5, 0.3, 1.2]
  - [7.5, 0.5, 1.3]
  - [11.5, 1.8, 1.4]
  - [14.5, 1.0, 1.5]
  - [16.0, -2.5, 1.5]
  - [13.0, -4.5, 1.6]
  - [8.0, -4.9, 1.6]
  - [3.0, -4.5, 1.5]
  - [-1.0, -2.5, 1.3]
  - [-1.5, 1.5, 1.3]
  - [1.0, 5.5, 1.5]
  - [5.5, 6.8, 1.6]
  - [10.0, 7.8, 1.6]
  - [14.5, 5.5, 1.5]
  - [12.8, 2.3, 1.4]
  - [8.5, 1.0, 1.3]
  - [4.0, 0.9, 1.2]
  - [1.0, 2.0, 1.2]
