# ci_iron_tank over DDS in REAL TIME, one process (the light variant of mission_realtime.yaml):
# the camera free-runs at 20 Hz on the wall clock (320x240), every stage takes the newest input and drops what it cannot keep up with,
# and vehicle_sim integrates at 50 Hz on the wall clock, flying on the newest /odom and plan
# (hovering when either is older than 0.5 s). report.json has the latency image stamp -> plan
# (latency_ms), image -> odometry, and every component's stage timings. docs/missions.md.
#   kestrel launch config/mission_realtime_ci.yaml     (report in build/mission_dds/realtime_ci/)
description: ci_iron_tank mission over DDS, one process, real time (20 Hz camera)
dds_config: cyclonedds/loopback.xml
domain_id: 44
processes:
  - name: onboard
    components:
      - type: sim_camera
        name: sim_camera
        parameters:
          world: config/worlds/iron_tank.yaml
          mode: vehicle
          epoch_s: 1.0
          rate_hz: 20
          width: 320
          fov_deg: 74.6
          height: 240
          qos: sensor            # best effort, keep-last: a late frame is dropped, never queued
          lockstep: false
          threads: 1
          max_range_m: 60        # as `kestrel mission run`: the far ground is sky, not aliased texture
      - type: stereo_depth
        name: stereo_depth
        parameters: {max_disparity: 48, max_range_m: 7.0, qos: sensor}
      - type: stereo_odometry
        name: stereo_odometry
        parameters: {initial_pose: [0.0, 0.0, 1.0, 0.2617993877991494], qos: sensor}  # the world's start, yaw 15 deg
      - type: octomap_mapper
        name: octomap_mapper
        parameters: {resolution: 0.1, max_range: 7.0, threads: 1, publish_octomap_full: false}
      - type: dstar_planner
        name: dstar_planner
        parameters: {resolution: 0.2, safety_radius: 1.4, replan_period_s: 1.0, stale_after_s: 1.0}
      - type: vehicle_sim
        name: vehicle_sim
        parameters:
          mission: config/missions/ci_iron_tank.yaml
          mode: realtime
          control_rate_hz: 50
          stale_after_s: 0.5
          out_dir: build/mission_dds/realtime_ci
          wait_for_components: [sim_camera, stereo_depth, stereo_odometry, octomap_mapper, dstar_planner]
