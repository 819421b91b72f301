# Thesis experiment 1 over DDS in REAL TIME, one process: the camera free-runs at 20 Hz on the
# wall clock (640x480), every stage takes the newest input and drops what it cannot keep up with,
# and vehicle_sim integrates at 50 Hz on the wall clock, flying on the newest /odom and plan
# (hovering when either is older than 0.5 s). report.json has the latency image stamp -> plan
# (latency_ms), image -> odometry, and every component's stage timings. docs/missions.md.
#   kestrel launch config/mission_realtime.yaml        (report in build/mission_dds/realtime/)
description: experiment1 mission over DDS, one process, real time (20 Hz camera)
dds_config: cyclonedds/loopback.xml
domain_id: 43
processes:
  - name: onboard
    components:
      - type: sim_camera
        name: sim_camera
        parameters:
          world: config/worlds/experiment1.yaml
          mode: vehicle
          epoch_s: 1.0
          rate_hz: 20
          width: 640
          height: 480
          qos: sensor            # best effort, keep-last: a late frame is dropped, never queued
          lockstep: false
          threads: 1
          max_range_m: 60        # as `kestrel mission run`: the far ground is sky, not aliased texture
      - type: stereo_depth
        name: stereo_depth
        parameters: {max_disparity: 96, max_range_m: 7.0, qos: sensor}
      - type: stereo_odometry
        name: stereo_odometry
        parameters: {initial_pose: [1.0, 1.0, 0.5, 0.4188790204786391], qos: sensor}  # the world's start, yaw 24 deg
      - type: octomap_mapper
        name: octomap_mapper
        parameters: {resolution: 0.1, max_range: 7.0, threads: 1, publish_octomap_full: false}
      - type: dstar_planner
        name: dstar_planner
        parameters: {resolution: 0.2, safety_radius: 1.4, replan_period_s: 1.0, stale_after_s: 1.0}
      - type: vehicle_sim
        name: vehicle_sim
        parameters:
          mission: config/missions/experiment1.yaml
          mode: realtime
          control_rate_hz: 50
          stale_after_s: 0.5
          out_dir: build/mission_dds/realtime
          wait_for_components: [sim_camera, stereo_depth, stereo_odometry, octomap_mapper, dstar_planner]
