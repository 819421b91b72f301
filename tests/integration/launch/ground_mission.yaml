# A light live mission for the ground-station browser test and for record/replay: experiment1's
# scripted flight rendered at 320x240 and 4 Hz (2 shared cores run all of this plus a browser),
# stereo_depth -> stereo_odometry -> octomap_mapper -> dstar_planner, one OS process each so every
# topic really crosses DDS. `kestrel ground` joins separately as a plain subscriber.
# The domain comes from $KESTREL_DOMAIN_ID (set by the test); dds_config keeps it on loopback.
description: ground-station test mission (experiment1, 320x240 @ 4 Hz)
dds_config: ../../../config/cyclonedds/loopback.xml
domain_id: 0
processes:
  - name: camera
    components:
      - type: sim_camera
        name: sim_camera
        parameters:
          world: experiment1
          mode: trajectory
          rate_hz: 4
          width: 320
          height: 240
          fov_deg: 74.6
          threads: 1
          qos: state
          # Frame 0 waits for stereo_depth and stereo_odometry, so both see the whole flight.
          wait_for_subscribers: 2
          duration_s: 120     # the pose holds at the goal after the 25 s spline
          exit_at_end: true
  - name: depth
    components:
      - type: stereo_depth
        name: stereo_depth
        parameters: {method: sgm, max_disparity: 64, max_range_m: 7, pixel_stride: 2, threads: 1, qos: state}
  - name: vo
    components:
      - type: stereo_odometry
        name: stereo_odometry
        # Starts where the world's trajectory does, so odom == map as the mapper assumes.
        parameters: {qos: state, max_features: 500, initial_pose: [1.0, 1.0, 0.5, 0.1457]}
  - name: mapper
    components:
      - type: octomap_mapper
        name: octomap_mapper
        parameters: {resolution: 0.1, max_range: 7.0, threads: 1, snapshot_period_s: 2}
  - name: planner
    components:
      - type: dstar_planner
        name: dstar_planner
        parameters: {resolution: 0.2, safety_radius: 0.5, unknown: free, stale_after_s: 3.0, replan_period_s: 1.0}
