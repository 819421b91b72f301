# Thesis path-planning dataset 3 (section 5.5.3): a single big non-uniform obstacle, the
# iron tank (rectangular base, wing-like tilted plates on top). Goal (9.5, 2.5, 2.5) m.
name: iron_tank
description: "thesis planning dataset 3: single iron structure obstacle"
seed: 505
ground: {height: 0.0, material: grass}
start: [0.0, 0.0, 1.0]
start_yaw_deg: 15
goal: [9.5, 2.5, 2.5]
objects:
  - {type: iron_structure, name: iron_tank, position: [5.0, 1.5], yaw_deg: 0, base_size: [4.0, 2.5, 1.6],
     wing_pairs: 2, wing_width: 1.6, wing_tilt_deg: 35, mast_height: 0.8}
  - {type: wall, name: far_wall, position: [18.0, 1.5], size: [0.4, 24.0, 3.0], material: bricks}
trajectory:
  speed: 0.8
  yaw: motion
  waypoints:
    - [0.0, 0.0, 1.0]
    - [2.5, -2.5, 1.5]
    - [6.0, -3.0, 2.0]
    - [9.0, -1.0, 2.5]
    - [9.5, 2.5, 2.5]
