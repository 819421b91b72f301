# DDS-Security key store and policies (`kestrel security init`). No DDS in the library:
# Cyclone's security plugins read the files it writes.
kestrel_library(kestrel_security
  SOURCES src/access_policy.cpp src/keystore.cpp
  DEPS kestrel_common)

kestrel_plugin(kestrel_security_cli
  SOURCES src/security_command.cpp
  DEPS kestrel_security nlohmann_json::nlohmann_json)

kestrel_test(security_test SOURCES test/access_policy_test.cpp test/keystore_test.cpp DEPS kestrel_security)
