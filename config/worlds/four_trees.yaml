# Thesis path-planning dataset 2 (section 5.5.2): four trees in a congested, confined space.
name: four_trees
description: "thesis planning dataset 2: four unevenly shaped trees close together"
seed: 404
ground: {height: 0.0, material: grass}
start: [0.0, 0.0, 1.2]
start_yaw_deg: 5
goal: [14.0, 1.0, 1.5]
objects:
  - {type: tree, name: tree_1, position: [5.0, -1.8], trunk_radius: 0.2, trunk_height: 2.4, crown_radii: [1.4, 1.2, 1.6]}
  - {type: tree, name: tree_2, position: [5.5, 2.6], trunk_radius: 0.24, trunk_height: 2.2, crown_radii: [1.5, 1.4, 1.8]}
  - {type: tree, name: tree_3, position: [9.5, -0.6], trunk_radius: 0.18, trunk_height: 2.6, crown_radii: [1.2, 1.3, 1.5]}
  - {type: tree, name: tree_4, position: [10.0, 4.0], trunk_radius: 0.26, trunk_height: 2.3, crown_radii: [1.6, 1.5, 1.9]}
  - {type: wall, name: hedge, position: [19.0, 1.0], size: [1.0, 16.0, 2.0], material: leaves}
trajectory:
  speed: 0.8
  yaw: motion
  waypoints:
    - [0.0, 0.0, 1.2]
    - [3.0, 0.3, 1.2]
    - [7.5, 0.5, 1.3]
    - [11.5, 1.8, 1.4]
    - [14.0, 1.0, 1.5]
