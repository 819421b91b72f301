# config/mission_multi_process.yaml with DDS-Security: every process joins the domain with the
# `onboard` identity of a key store (docs/security.md), so only participants holding a
# certificate of the same CA discover it; a ground-viewer may watch, only a ground-operator may
# send goals. Make the key store first (loopback base for one host, flight.xml for several):
#   kestrel security init out/security --base config/cyclonedds/loopback.xml
#   kestrel launch config/secure-mission.yaml                         (report in build/mission_dds/)
#   kestrel topic echo /odom --dds-config out/security/ground-viewer.xml   (watch from another shell)
description: ci_iron_tank mission over DDS, multi-process, lockstep, DDS-Security (onboard identity)
dds_config: ../out/security/onboard.xml   # made by `kestrel security init out/security`
domain_id: 42
processes:
  - name: camera
    restart: on-failure
    restart_backoff_s: 0.2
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
  - name: depth
    restart: on-failure
    restart_backoff_s: 0.2
    components:
      - type: stereo_depth
        name: stereo_depth
        parameters: {max_disparity: 48, max_range_m: 7.0, qos: state}
  - name: odometry
    restart: on-failure
    restart_backoff_s: 0.2
    components:
      - type: stereo_odometry
        name: stereo_odometry
        parameters: {initial_pose: [0.0, 0.0, 1.0, 0.2617993877991494], qos: state}  # the world's start, yaw 15 deg
  - name: mapping
    restart: on-failure
    restart_backoff_s: 0.2
    components:
      - type: octomap_mapper
        name: octomap_mapper
        parameters: {resolution: 0.1, max_range: 7.0, threads: 1, publish_octomap_full: false, match_timeout_s: 10}
  - name: planning
    restart: on-failure
    restart_backoff_s: 0.2
    components:
      - type: dstar_planner
        name: dstar_planner
        # No periodic or timer-driven replans in lockstep: every plan answers a frame.
        parameters: {resolution: 0.2, safety_radius: 1.4, replan_period_s: 0, stale_after_s: 60}
  - name: vehicle
    required: true
    components:
      - type: vehicle_sim
        name: vehicle_sim
        parameters:
          mission: config/missions/ci_iron_tank.yaml
          mode: lockstep
          out_dir: build/mission_dds/multi_process
          plan_timeout_s: 10
          wait_for_components: [sim_camera, stereo_depth, stereo_odometry, octomap_mapper, dstar_planner]
