# VO accuracy sequence for urban_canyon (issue 5): down the street through the 3.8 m gap, a wide U-turn before
# the street end, and back on the other side of the street, 1.6 m/s (~73 s). Clearance >= 0.5 m is checked by
# stereo_odometry_trajectories_test.
speed: 1.6
yaw: motion
waypoints:
  - [0.0, 0.0, 2.0]
  - [12.0, 0.5, 2.0]
  - [24.0, 0.0, 2.2]
  - [31.0, 0.0, 2.2]
  - [38.0, 0.0, 2.2]
  - [48.0, -0.8, 2.0]
  - [53.0, -2.8, 2.2]
  - [55.6, -2.2, 2.3]
  - [56.8, 0.0, 2.5]
  - [55.6, 2.2, 2.7]
  - [53.0, 2.8, 2.8]
  - [46.0, 1.2, 3.0]
  - [38.0, 0.2, 3.0]
  - [31.0, -0.2, 3.0]
  - [24.0, -0.5, 3.0]
  - [12.0, 1.5, 2.8]
  - [2.0, 1.0, 2.5]
