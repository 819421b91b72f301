# build/bin/kestrel: the one CLI. Links every kestrel_plugin() OBJECT library (components
# and CLI commands register themselves at static-initialisation time).
get_property(KESTREL_ALL_PLUGINS GLOBAL PROPERTY KESTREL_PLUGINS)
file(GLOB KESTREL_LAUNCHER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_executable(kestrel ${KESTREL_LAUNCHER_SOURCES})
target_include_directories(kestrel PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(kestrel PRIVATE kestrel_common ${KESTREL_ALL_PLUGINS})
if(TARGET kestrel_rt)
  # The supervisor uses the message helpers of convert.h (and with them OpenCV's headers), which
  # no plugin brings in when only runtime;demo are built.
  target_link_libraries(kestrel PRIVATE kestrel_rt kestrel_rt_convert)
endif()
kestrel_warnings(kestrel)
if(TARGET kestrel_security)
  # `kestrel bench dds --secure` makes a throw-away key store.
  target_link_libraries(kestrel PRIVATE kestrel_security)
  target_compile_definitions(kestrel PRIVATE KESTREL_HAVE_SECURITY=1)
endif()
