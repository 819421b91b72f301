# Thesis dataset 4 (section 4.4.6): people walking through the view. Person A walks in front
# of a deliberately textureless wall (stereo sees no background behind them: the hard case
# for clearing moving objects from the map); person B crosses in front of a brick building.
name: moving_people
description: "two walking people, one in front of a textureless wall"
seed: 606
ground: {height: 0.0, material: grass}
start: [0.0, 0.0, 1.5]
start_yaw_deg: 0
goal: [3.0, 0.0, 1.5]
objects:
  - {type: wall, name: plain_wall, position: [9.0, 2.5], size: [0.4, 7.0, 4.0], material: textureless}
  - {type: building, name: brick_building, position: [12.0, -6.5], size: [4.0, 11.0, 6.0], material: bricks}
  - {type: tree, name: tree, position: [7.5, -6.0], trunk_radius: 0.22, trunk_height: 2.4, crown_radius: 1.4}
people:
  - {name: person_a, waypoints: [[6.0, -3.5], [6.0, 5.0]], speed: 1.4, material: clothes}
  - {name: person_b, waypoints: [[4.5, -5.0], [4.5, 1.5]], speed: 1.4, phase: 3.0, material: clothes}
trajectory:
  speed: 0.2
  yaw: motion
  waypoints:
    - [0.0, 0.0, 1.5]
    - [2.0, 0.0, 1.5]
