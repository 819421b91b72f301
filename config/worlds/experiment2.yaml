# Thesis Experiment 2 (section 6.3): the same kind of outdoor scene flown in the other
# direction. The goal (17, 9, 6.5) m lies on a collision course with the big iron structure
# (seen from the start at (1, 1, 0.5)), a wall stands behind it and green plants are cluttered
# to the right of the start. The goal is reachable with >= 1.4 m clearance.
name: experiment2
description: "thesis experiment 2: goal behind the iron structure, wall, plants"
seed: 202
ground: {height: 0.0, material: grass}
lighting: {sun_direction: [-0.3, 0.5, 0.81], ambient: 0.38, diffuse: 0.7, sky: 0.88}
start: [1.0, 1.0, 0.5]
start_yaw_deg: 27
goal: [17.0, 9.0, 6.5]
objects:
  - {type: iron_structure, name: radar, position: [8.5, 4.8], yaw_deg: 27, base_size: [4.2, 2.6, 1.7],
     wing_pairs: 2, wing_width: 1.7, wing_tilt_deg: 32, mast_height: 0.9}
  - {type: ellipsoid, name: plant_a, center: [3.0, -2.0, 0.4], radii: [0.7, 0.6, 0.5], material: leaves}
  - {type: ellipsoid, name: plant_b, center: [4.6, -3.0, 0.45], radii: [0.8, 0.7, 0.55], material: leaves}
  - {type: ellipsoid, name: plant_c, center: [6.2, -2.4, 0.35], radii: [0.6, 0.6, 0.45], material: leaves}
  - {type: tree, name: tree_a, position: [5.0, 8.5], trunk_radius: 0.25, trunk_height: 2.5, crown_radii: [1.7, 1.6, 2.0]}
  - {type: tree, name: tree_b, position: [13.0, -1.5], trunk_radius: 0.22, trunk_height: 2.3, crown_radius: 1.6}
  - {type: tree, name: tree_c, position: [12.0, 11.5], trunk_radius: 0.28, trunk_height: 2.7, crown_radii: [1.9, 1.8, 2.1]}
  - {type: tree, name: tree_d, position: [20.5, 13.0], trunk_radius: 0.25, trunk_height: 2.4, crown_radius: 1.7}
  - {type: pole, name: direction_pole, position: [3.0, 5.5], radius: 0.06, height: 2.4}
  - {type: box, name: direction_sign, center: [3.0, 5.5, 2.2], size: [0.7, 0.08, 0.3], material: concrete}
  - {type: light_stand, name: light_stand, position: [15.0, 3.0], height: 4.0, pole_radius: 0.07}
  - {type: wall, name: wall, position: [23.0, 6.0], size: [0.4, 20.0, 3.5], material: bricks}
trajectory:
  speed: 1.0
  yaw: motion
  waypoints:
    - [1.0, 1.0, 0.5]
    - [4.0, 1.8, 1.5]
    - [7.0, 0.8, 2.5]
    - [10.5, 1.3, 3.5]
    - [13.5, 5.0, 5.0]
    - [17.0, 9.0, 6.5]
