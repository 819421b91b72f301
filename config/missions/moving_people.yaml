# Two people cross the camera's view at 1.4 m/s (one in front of a textureless wall) while
# the vehicle flies past them; the map must clear them and the path must stay clear.
name: moving_people
world: ../worlds/moving_people.yaml
vehicle: {max_speed_mps: 0.8, max_accel_mps2: 1.5, max_yaw_rate_rps: 0.8, radius_m: 0.35}
camera: {rate_hz: 10, width: 640, height: 480, max_disparity: 96}
mapping: {resolution_m: 0.1, max_range_m: 7.0}
planning: {safety_radius_m: 1.4, resolution_m: 0.2}
max_time_s: 60
pass: {reach_goal: true, max_collisions: 0, min_clearance_m: 1.0}
