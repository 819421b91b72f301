# Graph SLAM loop-closure sequence: 2.5 laps counter-clockwise around the four similar-looking trees
# of the four_trees world (≈ 41 m per lap, 102.8 m in all), inside the hedge. The trees look alike on
# purpose (perceptual aliasing): a loop edge between different trees is a false positive that
# geometric verification must reject.
# Clearance: the waypoint polyline keeps >= 1 m (horizontally) from every crown and >= 2.3 m from every
# trunk, and 4 m from the hedge.
# Render: kestrel sim sequence --world four_trees --trajectory config/trajectories/slam_four_trees.yaml \
#           --rate 10 --threads 1 --out /work/slam-seq/four_trees
speed: 1.0
yaw: motion
loop: false
waypoints:
  - [0.0, 0.0, 1.2]
  - [3.0, -4.0, 1.2]
  - [8.0, -4.8, 1.3]
  - [13.5, -3.0, 1.3]
  - [14.5, 2.5, 1.4]
  - [12.5, 7.0, 1.4]
  - [7.0, 6.5, 1.3]
  - [1.5, 4.5, 1.2]
  - [0.0, 0.0, 1.2]
  - [3.0, -4.0, 1.2]
  - [8.0, -4.8, 1.3]
  - [13.5, -3.0, 1.3]
  - [14.5, 2.5, 1.4]
  - [12.5, 7.0, 1.4]
  - [7.0, 6.5, 1.3]
  - [1.5, 4.5, 1.2]
  - [0.0, 0.0, 1.2]
  - [3.0, -4.0, 1.2]
  - [8.0, -4.8, 1.3]
  - [13.5, -3.0, 1.3]
