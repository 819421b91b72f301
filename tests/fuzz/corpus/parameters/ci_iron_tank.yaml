# Reduced mission for CI: the iron-tank world at 320x240.
name: ci_iron_tank
world: ../worlds/iron_tank.yaml
vehicle: {max_speed_mps: 1.0, max_accel_mps2: 1.5, max_yaw_rate_rps: 0.8, radius_m: 0.35}
camera: {rate_hz: 10, width: 320, height: 240, max_disparity: 48}
mapping: {resolution_m: 0.1, max_range_m: 7.0}
planning: {safety_radius_m: 1.4, resolution_m: 0.2}
max_time_s: 60
pass: {reach_goal: true, max_collisions: 0, min_clearance_m: 1.0}
