dds_config: ../cyclonedds/loopback.xml
heartbeat_timeout_s: 0
processes:
  - components:
      - type: stereo_depth
        remap:
          ? [not, a, scalar]
          : /x
