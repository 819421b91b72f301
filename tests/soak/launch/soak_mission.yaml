# The soak's mission for vehicle_sim (tests/soak, issue 11 item 4): thesis experiment 1's world,
# shuttling between the far corner (19, 9, 3) and the start corner (1, 1, 1.5) 16 times (~22 m a
# leg, ~24 s measured at 1 m/s: ~12.8 minutes of flight, enough for the longest soak of 12
# minutes plus start-up). vehicle_sim has no "repeat" mode, so the legs are spelled out as via
# points; when they run out the vehicle stops and the soak fails on "vehicle not flying", never
# silently. No more legs than needed: vehicle_sim plans a reference path for every leg on the exact
# world when it starts (~0.6 s of CPU a leg, RSS swinging by ~100 MB meanwhile), which the warm-up
# has to absorb.
# Flying the same two legs over and over is deliberate: after the first round trip the map stops
# growing, so RSS after the warm-up measures leaks, not exploration.
name: soak_shuttle
description: "soak: experiment1, 16 round trips between (19, 9, 3) and (1, 1, 1.5)"
world: ../../../config/worlds/experiment1.yaml
vehicle: {max_speed_mps: 1.0, max_accel_mps2: 1.5, max_yaw_rate_rps: 0.8, radius_m: 0.35}
camera: {rate_hz: 20, width: 320, height: 240, max_disparity: 64}
mapping: {resolution_m: 0.1, max_range_m: 7.0}
planning: {safety_radius_m: 1.4, resolution_m: 0.2}
max_time_s: 3600
pass: {reach_goal: true, max_collisions: 0, min_clearance_m: 1.0}
via: [
  [19.0, 9.0, 3.0], [1.0, 1.0, 1.5], [19.0, 9.0, 3.0], [1.0, 1.0, 1.5],
  [19.0, 9.0, 3.0], [1.0, 1.0, 1.5], [19.0, 9.0, 3.0], [1.0, 1.0, 1.5],
  [19.0, 9.0, 3.0], [1.0, 1.0, 1.5], [19.0, 9.0, 3.0], [1.0, 1.0, 1.5],
  [19.0, 9.0, 3.0], [1.0, 1.0, 1.5], [19.0, 9.0, 3.0], [1.0, 1.0, 1.5],
  [19.0, 9.0, 3.0], [1.0, 1.0, 1.5], [19.0, 9.0, 3.0], [1.0, 1.0, 1.5],
  [19.0, 9.0, 3.0], [1.0, 1.0, 1.5], [19.0, 9.0, 3.0], [1.0, 1.0, 1.5],
  [19.0, 9.0, 3.0], [1.0, 1.0, 1.5], [19.0, 9.0, 3.0], [1.0, 1.0, 1.5],
  [19.0, 9.0, 3.0], [1.0, 1.0, 1.5], [19.0, 9.0, 3.0]
]
goal: [1.0, 1.0, 1.5]
