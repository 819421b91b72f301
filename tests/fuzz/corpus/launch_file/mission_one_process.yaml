# The closed-loop mission composed over DDS in ONE process (intra-process delivery), lockstep:
# sim_camera (vehicle mode) -> stereo_depth -> stereo_odometry -> octomap_mapper -> dstar_planner
# -> vehicle_sim (flies on /odom, scores against ground truth, writes report.json) -> sim_camera.
# The vehicle's pose on /sim/vehicle_pose is also the camera's acknowledgement, so every frame is
# rendered at the pose the previous plan produced. docs/missions.md.
#   kestrel launch config/mission_one_process.yaml        (report in build/mission_dds/)
description: ci_iron_tank mission over DDS, one process, lockstep
dds_config: cyclonedds/loopback.xml
domain_id: 41
processes:
  - name: onboard
    components:
      - type: sim_camera
        name: sim_camera
        parameters:
          world: config/worlds/iron_tank.yaml
          mode: vehicle
          epoch_s: 1.0           # frame stamps from 1 s: the take-off pose (stamp 0) never acks a frame
          rate_hz: 10            # = the mission's camera.rate_hz (the vehicle steps 1/rate per frame)
          width: 320
          height: 240
          fov_deg: 74.6          # the field of view of the default 640x480, fx = 420 camera
          qos: state             # lossless frames in lockstep
          lockstep: true
          ack_topic: /sim/vehicle_pose
          ack_type: pose_stamped
          ack_timeout_s: 20
          wait_for_subscribers: 2
          threads: 1
          max_range_m: 60        # as `kestrel mission run`: the far ground is sky, not aliased texture
      - type: stereo_depth
        name: stereo_depth
        parameters: {max_disparity: 48, max_range_m: 7.0, qos: state}
      - type: stereo_odometry
        name: stereo_odometry
        parameters: {initial_pose: [0.0, 0.0, 1.0, 0.2617993877991494], qos: state}  # the world's start, yaw 15 deg
      - type: octomap_mapper
        name: octomap_mapper
        parameters: {resolution: 0.1, max_range: 7.0, threads: 1, publish_octomap_full: false, match_timeout_s: 10}
      - type: dstar_planner
        name: dstar_planner
        # No periodic or timer-driven replans in lockstep: every plan answers a frame.
        parameters: {resolution: 0.2, safety_radius: 1.4, replan_period_s: 0, stale_after_s: 60}
      - type: vehicle_sim
        name: vehicle_sim
        parameters:
          mission: config/missions/ci_iron_tank.yaml
          mode: lockstep
          out_dir: build/mission_dds/one_process
          plan_timeout_s: 10
          wait_for_components: [sim_camera, stereo_depth, stereo_odometry, octomap_mapper, dstar_planner]
