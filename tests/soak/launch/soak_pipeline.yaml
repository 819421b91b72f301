# Soak pipeline (tests/soak, issue 11 item 4): experiment1 rendered at 320x240 and 20 Hz on the wall
# clock (640x480 SGM + VO + rendering cannot keep 20 Hz on 2 shared cores), flying the closed
# loop of soak_loop.yaml (one lap of vo_experiment1 around the iron structure) forever;
# sim_camera -> stereo_depth -> stereo_odometry, stereo_depth -> octomap_mapper -> dstar_planner,
# one OS process per component so every topic crosses DDS and each process has its own RSS.
# Real time: best-effort `sensor` frames, every stage takes the newest input and drops the rest.
# The mapper and the planner take the pose from /sim/ground_truth rather than /odom: over a
# 10-minute loop VO drift would keep adding genuinely new voxels, and map growth would hide (or be
# mistaken for) a leak. VO still processes every frame it can and /odom is measured.
# The soak test (tests/soak/soak_test.cpp) publishes the goals and stops the run with SIGINT.
# The domain comes from $KESTREL_DOMAIN_ID (set by ctest); dds_config keeps it on loopback.
description: soak pipeline (experiment1 loop, 320x240 @ 20 Hz, real time, one process per component)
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
          trajectory: tests/soak/launch/soak_loop.yaml
          rate_hz: 20
          width: 320
          height: 240
          fov_deg: 74.6
          threads: 1
          qos: sensor
          lockstep: false
          max_range_m: 60
          duration_s: 1000000   # the loop repeats; the test ends the run
          exit_at_end: false
  - name: depth
    components:
      - type: stereo_depth
        name: stereo_depth
        parameters: {method: sgm, max_disparity: 64, max_range_m: 7, pixel_stride: 2, threads: 1, qos: sensor}
  - name: vo
    components:
      - type: stereo_odometry
        name: stereo_odometry
        # The loop's start, yaw along the closing Catmull-Rom tangent.
        parameters: {qos: sensor, max_features: 500, publish_tf: false, initial_pose: [2.0, 0.9, 1.0, -0.6747]}
  - name: mapper
    components:
      - type: octomap_mapper
        name: octomap_mapper
        parameters: {resolution: 0.1, max_range: 7.0, threads: 1, snapshot_period_s: 2, publish_octomap_full: false,
                     pose_topic: /sim/ground_truth}
  - name: planner
    components:
      - type: dstar_planner
        name: dstar_planner
        remap: {/odom: /sim/ground_truth}
        parameters: {resolution: 0.2, safety_radius: 0.5, unknown: free, stale_after_s: 1.0, replan_period_s: 1.0}
