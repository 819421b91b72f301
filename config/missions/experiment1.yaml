# Thesis experiment 1 (section 6.2): from (1, 1, 0.5) to (19, 9, 5.5) past trees, the direction
# pole, the iron structure and the light stand. The README's main job.
name: experiment1
description: "thesis experiment 1"
world: ../worlds/experiment1.yaml
vehicle: {max_speed_mps: 1.0, max_accel_mps2: 1.5, max_yaw_rate_rps: 0.8, radius_m: 0.35}
camera: {rate_hz: 10, width: 640, height: 480, max_disparity: 96}
mapping: {resolution_m: 0.1, max_range_m: 7.0}
planning: {safety_radius_m: 1.4, resolution_m: 0.2}
max_time_s: 90
pass: {reach_goal: true, max_collisions: 0, min_clearance_m: 1.0}
