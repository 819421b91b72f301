# A 10 m wide street between tall buildings; halfway along, two buildings jut into the
# street and leave a 3.8 m gap: wide enough for a vehicle needing 1.4 m clearance
# (3.8 - 2 x 1.4 = 1.0 m of free corridor), too narrow for 2 m. The bounds cap the flight
# altitude below the roofs, so the only way to the goal is through the gap.
name: urban_canyon
description: "street canyon with a 3.8 m gap between buildings"
seed: 707
ground: {height: 0.0, material: asphalt}
bounds: {min: [-3.0, -9.0, 0.0], max: [63.0, 9.0, 14.0]}
start: [0.0, 0.0, 2.0]
start_yaw_deg: 0
goal: [58.0, 0.0, 2.0]
objects:
  - {type: building, name: left_1, position: [3.5, 11.5], size: [17.0, 13.0, 20.0], material: bricks}
  - {type: building, name: left_2, position: [19.0, 11.5], size: [14.0, 13.0, 24.0], material: concrete}
  - {type: building, name: left_3, position: [33.0, 11.5], size: [14.0, 13.0, 19.0], material: bricks}
  - {type: building, name: left_4, position: [46.0, 11.5], size: [12.0, 13.0, 26.0], material: concrete}
  - {type: building, name: left_5, position: [58.5, 11.5], size: [13.0, 13.0, 21.0], material: bricks}
  - {type: building, name: right_1, position: [5.0, -11.5], size: [20.0, 13.0, 22.0], material: concrete}
  - {type: building, name: right_2, position: [21.0, -11.5], size: [12.0, 13.0, 18.5], material: bricks}
  - {type: building, name: right_3, position: [36.0, -11.5], size: [18.0, 13.0, 25.0], material: concrete}
  - {type: building, name: right_4, position: [55.0, -11.5], size: [20.0, 13.0, 20.0], material: bricks}
  - {type: building, name: gap_left, position: [31.0, 3.45], size: [6.0, 3.1, 20.0], material: concrete}
  - {type: building, name: gap_right, position: [31.0, -3.45], size: [6.0, 3.1, 20.0], material: bricks}
  - {type: building, name: street_end, position: [69.0, 0.0], size: [6.0, 36.0, 15.0], material: bricks}
  - {type: pole, name: lamp_1, position: [9.0, 4.3], radius: 0.1, height: 5.0}
  - {type: pole, name: lamp_2, position: [21.0, -4.3], radius: 0.1, height: 5.0}
  - {type: pole, name: lamp_3, position: [44.0, 4.3], radius: 0.1, height: 5.0}
  - {type: box, name: parked_van, position: [14.0, -3.6], size: [5.0, 2.0, 2.4], material: metal}
  - {type: box, name: kiosk, position: [50.0, 3.8], size: [2.0, 1.6, 2.6], material: textureless}
trajectory:
  speed: 2.0
  yaw: motion
  waypoints:
    - [0.0, 0.0, 2.0]
    - [12.0, 0.5, 2.0]
    - [24.0, 0.0, 2.2]
    - [31.0, 0.0, 2.2]
    - [38.0, 0.0, 2.2]
    - [48.0, -0.8, 2.0]
    - [58.0, 0.0, 2.0]
