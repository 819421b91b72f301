domain_id: 0
heartbeat_timeout_s: 0.1
processes:
  - name: p
    components:
      - type: no_such_type
  - name: p
    components: []
