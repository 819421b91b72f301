# The simulated stereo camera alone: flies experiment1's scripted trajectory open loop at 10 Hz
# (320x240 to stay light) and exits at its end. Watch it with
#   kestrel topic hz /stereo/frame      kestrel topic echo /sim/ground_truth --count 1
description: sim_camera on experiment1, trajectory mode
dds_config: cyclonedds/loopback.xml
domain_id: 0
processes:
  - name: camera
    components:
      - type: sim_camera
        name: sim_camera
        parameters:
          world: experiment1
          mode: trajectory
          rate_hz: 10
          width: 320
          height: 240
          fov_deg: 74.6      # the field of view of the default 640x480, fx = 420 camera
          exit_at_end: true
