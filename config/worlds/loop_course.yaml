# A ~180 m closed loop around a central block of buildings, lined with trees, poles, walls
# and a few textureless surfaces: for loop-closure and long-run drift tests.
name: loop_course
description: "180 m loop around a building block (loop closure, drift)"
seed: 808
ground: {height: 0.0, material: grass}
start: [0.0, 0.0, 2.0]
start_yaw_deg: 0
goal: [0.0, 30.0, 2.0]
objects:
  - {type: building, name: block_west, position: [21.0, 15.0], size: [18.0, 14.0, 10.0], material: bricks}
  - {type: building, name: block_east, position: [42.0, 15.0], size: [16.0, 14.0, 14.0], material: concrete}
  - {type: wall, name: block_link, position: [31.5, 15.0], size: [3.0, 6.0, 3.0], material: textureless}
  - {type: tree, name: t_s1, position: [8.0, -6.0], trunk_radius: 0.25, trunk_height: 2.5, crown_radius: 1.8}
  - {type: tree, name: t_s2, position: [22.0, -6.5], trunk_radius: 0.3, trunk_height: 2.8, crown_radii: [2.0, 1.8, 2.2]}
  - {type: tree, name: t_s3, position: [36.0, -6.0], trunk_radius: 0.22, trunk_height: 2.4, crown_radius: 1.6}
  - {type: tree, name: t_s4, position: [51.0, -6.5], trunk_radius: 0.28, trunk_height: 2.6, crown_radius: 1.9}
  - {type: tree, name: t_n1, position: [12.0, 36.5], trunk_radius: 0.25, trunk_height: 2.5, crown_radius: 1.7}
  - {type: tree, name: t_n2, position: [30.0, 37.0], trunk_radius: 0.3, trunk_height: 2.9, crown_radii: [2.1, 1.9, 2.3]}
  - {type: tree, name: t_n3, position: [47.0, 36.5], trunk_radius: 0.22, trunk_height: 2.3, crown_radius: 1.5}
  - {type: wall, name: wall_east, position: [69.0, 15.0], size: [0.5, 40.0, 4.0], material: bricks}
  - {type: wall, name: wall_west, position: [-9.0, 15.0], size: [0.5, 40.0, 3.5], material: concrete}
  - {type: building, name: shed_south, position: [62.0, -9.0], size: [6.0, 5.0, 3.0], material: metal}
  - {type: building, name: shed_north, position: [-2.0, 41.0], size: [6.0, 4.0, 3.5], material: bricks}
  - {type: pole, name: pole_1, position: [62.0, 8.0], radius: 0.08, height: 4.0}
  - {type: pole, name: pole_2, position: [-4.5, 22.0], radius: 0.08, height: 4.0}
  - {type: light_stand, name: lamp_1, position: [30.0, 5.5], height: 4.5}
  - {type: light_stand, name: lamp_2, position: [30.0, 25.0], height: 4.5}
  - {type: iron_structure, name: tank, position: [64.0, 24.0], yaw_deg: 90, base_size: [4.0, 2.4, 1.6]}
trajectory:
  speed: 2.0
  yaw: motion
  loop: true
  waypoints:
    - [0.0, 0.0, 2.0]
    - [30.0, -0.5, 2.0]
    - [58.0, 0.0, 2.0]
    - [60.0, 15.0, 2.2]
    - [58.0, 30.0, 2.0]
    - [30.0, 30.5, 2.0]
    - [2.0, 30.0, 2.0]
    - [-1.0, 15.0, 2.2]
