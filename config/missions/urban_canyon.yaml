# Closed-loop mission in the "urban_canyon" world (start and goal from the world file).
name: urban_canyon
world: ../worlds/urban_canyon.yaml
vehicle: {max_speed_mps: 1.0, max_accel_mps2: 1.5, max_yaw_rate_rps: 0.8, radius_m: 0.35}
camera: {rate_hz: 10, width: 640, height: 480, max_disparity: 96}
mapping: {resolution_m: 0.1, max_range_m: 7.0}
planning: {safety_radius_m: 1.4, resolution_m: 0.2}
max_time_s: 150
pass: {reach_goal: true, max_collisions: 0, min_clearance_m: 1.0}
