# The runtime demo pipeline composed in one process (one participant, intra-process delivery).
description: demo pipeline, one process
dds_config: cyclonedds/loopback.xml
domain_id: 0
processes:
  - name: onboard
    components:
      - type: demo_source
        name: source
        parameters: {rate_hz: 50, count: 0}
      - type: demo_relay
        name: relay
        parameters: {multiply: 3}
      - type: demo_sink
        name: sink
