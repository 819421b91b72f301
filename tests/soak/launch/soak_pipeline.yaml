# Soak mission (tests/soak, issue 11 item 4): thesis experiment 1 in REAL TIME with the vehicle
# flying, one OS process per component so every topic crosses DDS and each process has its own RSS:
#   sim_camera (renders at the newest /sim/vehicle_pose, 20 Hz on the wall clock, 320x240)
#     -> stereo_depth -> stereo_odometry
#     -> stereo_depth -> octomap_mapper -> dstar_planner -> vehicle_sim (pure pursuit on the
#        planner's path, 50 Hz on the wall clock, stale-input watchdog) -> /sim/vehicle_pose -> sim_camera
# vehicle_sim flies soak_mission.yaml: 32 round trips between two corners of the world, its own
# goals one after the other (the test publishes none).
# 320x240, not 640x480: rendering + SGM + VO + mapping at 640x480 cannot come close to 20 Hz on 2 cores.
# Real time: best-effort `sensor` frames, every stage takes the newest input and drops the rest.
# Mapper, planner and vehicle take the pose from /sim/ground_truth rather than /odom: over ten
# minutes of shuttling, VO drift would keep adding genuinely new voxels (map growth would hide, or
# be mistaken for, a leak) and would steer the vehicle off the planned corridor. VO still runs on
# every frame it gets; the test measures its latency and its drift against ground truth.
# The soak test (tests/soak/soak_test.cpp) watches over DDS and /proc and stops the run with SIGINT.
# The domain comes from $KESTREL_DOMAIN_ID (set by ctest); dds_config keeps it on loopback.
description: soak mission (experiment1 shuttle, vehicle_sim, 320x240 @ 20 Hz, real time, one process per component)
dds_config: ../../../config/cyclonedds/loopback.xml
domain_id: 0
processes:
  - name: camera
    components:
      - type: sim_camera
        name: sim_camera
        parameters:
          world: experiment1
          mode: vehicle
          epoch_s: 1.0           # stamps > 0: the planner's source_stamp must stay an image stamp
          rate_hz: 20
          width: 320
          height: 240
          fov_deg: 74.6
          threads: 1
          qos: sensor
          lockstep: false
          max_range_m: 60
  - name: depth
    components:
      - type: stereo_depth
        name: stereo_depth
        parameters: {method: sgm, max_disparity: 64, max_range_m: 7, pixel_stride: 2, threads: 1, qos: sensor}
  - name: vo
    components:
      - type: stereo_odometry
        name: stereo_odometry
        # experiment1's start, yaw 24 deg.
        parameters: {qos: sensor, max_features: 500, publish_tf: false, initial_pose: [1.0, 1.0, 0.5, 0.4188790204786391]}
  - name: mapper
    components:
      - type: octomap_mapper
        name: octomap_mapper
        # The mapper's defaults on purpose: its dynamic clearing keeps thin structures seen edge-on
        # (hit memory, docs/mapping.md), which soak_map_test checks on a recorded soak flight.
        parameters: {resolution: 0.1, max_range: 7.0, threads: 1, snapshot_period_s: 2, publish_octomap_full: false,
                     pose_topic: /sim/ground_truth}
  - name: planner
    components:
      - type: dstar_planner
        name: dstar_planner
        remap: {/odom: /sim/ground_truth}
        parameters: {resolution: 0.2, safety_radius: 1.4, stale_after_s: 1.0, replan_period_s: 1.0}
  - name: vehicle
    components:
      - type: vehicle_sim
        name: vehicle_sim
        parameters:
          mission: tests/soak/launch/soak_mission.yaml
          mode: realtime
          control_rate_hz: 50
          stale_after_s: 0.5
          pose_topic: /sim/ground_truth
          exit_at_end: false     # the test ends the run; out of legs, the vehicle stops and the test fails
          wait_for_components: [sim_camera, stereo_depth, stereo_odometry, octomap_mapper, dstar_planner]
