# The soak flight: the first lap of config/trajectories/vo_experiment1.yaml (around the iron
# structure, the pole and the light stand, ~45 m, 1.2 m/s, clearance >= 0.5 m as checked for that
# file), closed back to its start. One lap is ~40 s of sim time (~60 s of wall time when rendering
# holds the camera at ~13 Hz), so the 2-minute warm-up of a 10-minute soak has seen the whole lap
# twice and the map stops growing: RSS after warm-up measures leaks, not exploration.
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
