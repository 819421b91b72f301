# Thesis Experiment 1 (section 6.2, also the path-planning dataset 1 of section 5.5.1): a
# static outdoor scene on grass with trees, a direction pole, the big iron structure
# ("radar"), a light stand, a bin and a wall. The vehicle starts at (1, 1, 0.5) and flies
# to the goal (19, 9, 5.5) m; everything near the start-goal corridor leaves >= 1.4 m clearance.
name: experiment1
description: "thesis experiment 1: trees, direction pole, iron structure, light stand"
seed: 101
ground: {height: 0.0, material: grass}
lighting: {sun_direction: [0.45, 0.35, 0.82], ambient: 0.35, diffuse: 0.75, sky: 0.85}
start: [1.0, 1.0, 0.5]
start_yaw_deg: 24
goal: [19.0, 9.0, 5.5]
objects:
  - {type: iron_structure, name: radar, position: [10.0, 4.0], yaw_deg: 20, base_size: [4.0, 2.5, 1.6],
     wing_pairs: 2, wing_width: 1.6, wing_tilt_deg: 35, mast_height: 0.8}
  - {type: tree, name: tree_a, position: [6.0, -2.0], trunk_radius: 0.22, trunk_height: 2.6, crown_radii: [1.6, 1.6, 1.9]}
  - {type: tree, name: tree_b, position: [7.0, 9.5], trunk_radius: 0.25, trunk_height: 2.4, crown_radii: [1.8, 1.7, 2.0]}
  - {type: tree, name: tree_c, position: [14.5, -1.5], trunk_radius: 0.2, trunk_height: 2.2, crown_radius: 1.5}
  - {type: tree, name: tree_d, position: [15.0, 12.5], trunk_radius: 0.3, trunk_height: 2.8, crown_radii: [2.0, 1.8, 2.2]}
  - {type: tree, name: tree_e, position: [22.0, 2.5], trunk_radius: 0.25, trunk_height: 2.5, crown_radius: 1.8}
  - {type: pole, name: direction_pole, position: [4.0, 4.5], radius: 0.06, height: 2.4}
  - {type: box, name: direction_sign, center: [4.0, 4.5, 2.2], size: [0.08, 0.7, 0.3], yaw_deg: 10, material: concrete}
  - {type: light_stand, name: light_stand, position: [18.5, 3.5], height: 4.0, pole_radius: 0.07}
  - {type: box, name: bin, position: [12.5, 8.0], size: [0.6, 0.6, 1.0], material: metal}
  - {type: wall, name: back_wall, position: [27.0, 5.0], size: [0.4, 24.0, 3.0], material: bricks}
trajectory:
  speed: 1.0
  yaw: motion
  waypoints:
    - [1.0, 1.0, 0.5]
    - [4.0, 1.2, 1.2]
    - [8.5, 0.3, 1.8]
    - [12.5, 1.2, 2.2]
    - [15.5, 4.0, 3.0]
    - [17.5, 7.0, 4.5]
    - [19.0, 9.0, 5.5]
