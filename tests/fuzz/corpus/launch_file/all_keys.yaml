description: every key the loader knows, with remaps and restart policies
domain_id: 232
dds_config: <CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo"/></Interfaces></General></Domain></CycloneDDS>
clock: data
heartbeat_timeout_s: 0.5
processes:
  - name: a
    restart: on-failure
    max_restarts: 1000
    restart_backoff_s: 60
    required: true
    components:
      - type: demo_source
        name: src
        parameters: {rate_hz: 5, nested: {deep: [1, 2, 3]}}
        remap: {/demo/ping: /x/ping, /other: /y}
  - name: b
    restart: never
    components:
      - {type: demo_sink, remap: {}}
      - {type: demo_relay, name: relay2, parameters: {}}
