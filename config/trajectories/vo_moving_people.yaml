# VO accuracy sequence for moving_people (issue 5): three 4.5 m radius laps at 1.2 m/s over the two walking
# people (2.2-3.0 m high, above their 1.8 m), facing the textureless wall, the brick building and the tree in
# turn. Clearance >= 0.5 m to the moving people at each time is checked by stereo_odometry_trajectories_test.
speed: 1.2
yaw: motion
loop: true
waypoints:
  - [-2.5, -0.5, 2.2]
  - [-1.2, -3.7, 2.3]
  - [2.0, -5.0, 2.4]
  - [5.2, -3.7, 2.5]
  - [6.5, -0.5, 2.6]
  - [5.2, 2.7, 2.7]
  - [2.0, 4.0, 2.8]
  - [-1.2, 2.7, 2.9]
  - [-2.6, -0.4, 3.0]
  - [-1.2, -3.6, 2.9]
  - [2.0, -4.9, 2.8]
  - [5.2, -3.6, 2.7]
  - [6.5, -0.4, 2.6]
  - [5.2, 2.8, 2.5]
  - [2.0, 4.1, 2.4]
  - [-1.2, 2.8, 2.3]
  - [-2.7, -0.6, 2.2]
  - [-1.3, -3.8, 2.2]
  - [2.0, -5.1, 2.3]
  - [5.2, -3.8, 2.5]
  - [6.4, -0.6, 2.7]
  - [5.1, 2.6, 2.6]
  - [2.0, 3.9, 2.4]
  - [-1.1, 2.6, 2.3]
