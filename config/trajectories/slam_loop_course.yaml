# Graph SLAM loop-closure sequence: 2.25 laps of the loop_course block (≈ 180 m per lap), open path so it
# starts and ends at rest. Lap 2 and the final quarter drive the same waypoints as lap 1, so every part of
# the block is revisited from the same side and heading (bag-of-words loop closure needs similar views).
# Render: kestrel sim sequence --world loop_course --trajectory config/trajectories/slam_loop_course.yaml \
#           --rate 10 --threads 1 --out /work/slam-seq/loop_course
speed: 2.0
yaw: motion
loop: false
waypoints:
  - [0.0, 0.0, 2.0]
  - [30.0, -0.5, 2.0]
  - [58.0, 0.0, 2.0]
  - [60.0, 15.0, 2.2]
  - [58.0, 30.0, 2.0]
  - [30.0, 30.5, 2.0]
  - [2.0, 30.0, 2.0]
  - [-1.0, 15.0, 2.2]
  - [0.0, 0.0, 2.0]
  - [30.0, -0.5, 2.0]
  - [58.0, 0.0, 2.0]
  - [60.0, 15.0, 2.2]
  - [58.0, 30.0, 2.0]
  - [30.0, 30.5, 2.0]
  - [2.0, 30.0, 2.0]
  - [-1.0, 15.0, 2.2]
  - [0.0, 0.0, 2.0]
  - [30.0, -0.5, 2.0]
  - [58.0, 0.0, 2.0]
