# Long mission (~190 m): once around the building block and back over the start, then along
# the first leg again in the take-off heading, so the camera sees the take-off views a second
# time and SLAM can close the loop (arriving at the start from the north it looks south and shares
# almost nothing with the first frames: one lap to [1, 0] closed no loop). Drift over distance
# shows in the ATE.
name: loop_course
world: ../worlds/loop_course.yaml
via: [[30.0, -0.5, 2.0], [58.0, 0.0, 2.0], [60.0, 15.0, 2.2], [58.0, 30.0, 2.0], [30.0, 30.5, 2.0], [2.0, 30.0, 2.0],
      [-1.0, 15.0, 2.2], [1.0, 0.0, 2.0]]
goal: [16.0, -0.3, 2.0]
goal_tolerance_m: 1.5
vehicle: {max_speed_mps: 2.0, max_accel_mps2: 2.0, max_yaw_rate_rps: 1.0, radius_m: 0.35, lookahead_m: 2.0}
camera: {rate_hz: 10, width: 640, height: 480, max_disparity: 96}
mapping: {resolution_m: 0.1, max_range_m: 7.0}
planning: {safety_radius_m: 1.4, resolution_m: 0.2}
# SLAM closes the loop when the camera sees the start again; the map is re-integrated at the
# corrected keyframe poses.
slam: {enabled: true, reintegrate_map: true}
max_time_s: 240
pass: {reach_goal: true, max_collisions: 0, min_clearance_m: 1.0}
