# The same demo pipeline, one component per supervised process (DDS between them).
description: demo pipeline, three processes
dds_config: cyclonedds/loopback.xml
domain_id: 0
processes:
  - name: camera
    restart: on-failure
    components:
      - type: demo_source
        name: source
        parameters: {rate_hz: 50, count: 0}
  - name: compute
    restart: on-failure
    components:
      - type: demo_relay
        name: relay
        parameters: {multiply: 3}
  - name: sink
    restart: on-failure
    components:
      - type: demo_sink
        name: sink
