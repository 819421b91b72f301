# Small components for the demo pipeline and the runtime's integration tests:
# demo_source -> demo_relay -> demo_sink over kestrel Ping messages.
kestrel_plugin(kestrel_demo_components SOURCES src/demo_components.cpp DEPS kestrel_rt)
