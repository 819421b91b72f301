# The soak's clearance finding without DDS: a recorded soak flight replayed through the soak's
# camera, stereo depth and mapper settings; the planner's grid must block where it came too close.
if(TARGET kestrel_stereo_sim AND TARGET kestrel_stereo_depth AND TARGET kestrel_octomap_mapper AND
   TARGET kestrel_dstar_planner)
  add_library(kestrel_soak_replay STATIC soak_replay.cpp)
  target_link_libraries(kestrel_soak_replay PUBLIC kestrel_stereo_sim kestrel_stereo_depth kestrel_octomap_mapper
                        kestrel_dstar_planner)
  kestrel_warnings(kestrel_soak_replay)
  kestrel_test(soak_map_test SOURCES soak_map_test.cpp DEPS kestrel_soak_replay)
  # Diagnostic (not a test): why each open position of the replay is open (tests/soak/README.md).
  # The two recorded 10-minute flights replay in ~3 min each on an idle core: `long`.
  if(KESTREL_BUILD_TESTS)
    foreach(flight soak_10min_flight soak_10min_s5_flight)
      add_test(NAME soak_map_test_${flight} COMMAND soak_map_test WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
      set_tests_properties(soak_map_test_${flight} PROPERTIES LABELS long TIMEOUT 1200
                           ENVIRONMENT "KESTREL_SOAK_FLIGHT=tests/soak/data/${flight}.csv")
    endforeach()
    add_executable(soak_map_trace soak_map_trace.cpp)
    target_link_libraries(soak_map_trace PRIVATE kestrel_soak_replay)
    kestrel_warnings(soak_map_trace)
  endif()
endif()

# Real-time soak of the mission with the vehicle flying (issue 11 item 4). Ten minutes by default
# ($KESTREL_SOAK_MINUTES, max 12: the legs of launch/soak_mission.yaml), so `long` and `soak`: run it with tools/soak.sh [minutes].
if(NOT (TARGET kestrel_stereo_sim_component AND TARGET kestrel_stereo_depth_component AND
        TARGET kestrel_stereo_odometry_component AND TARGET kestrel_octomap_mapper_component AND
        TARGET kestrel_dstar_planner_component AND TARGET kestrel_mission_component))
  return()
endif()
kestrel_test(soak_test
  SOURCES soak_test.cpp ${CMAKE_SOURCE_DIR}/tests/integration/process_util.cpp
  DEPS kestrel_rt kestrel_rt_convert kestrel_stereo_sim nlohmann_json::nlohmann_json
  TIMEOUT 1500
  LABELS long soak)
target_include_directories(soak_test PRIVATE ${CMAKE_SOURCE_DIR}/tests/integration)
add_dependencies(soak_test kestrel)
