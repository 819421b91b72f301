# Integration tests: real kestrel processes talking DDS on loopback, each test on its own
# domain id (kestrel_test assigns it).
if(NOT TARGET kestrel_rt)
  return()
endif()
kestrel_test(integration_runtime_test
  SOURCES runtime_integration_test.cpp process_util.cpp
  DEPS kestrel_common
  TIMEOUT 240)
add_dependencies(integration_runtime_test kestrel kestrel_c_listener)

# A ground-station-style subscriber written in plain C against the generated IDL code only:
# no Kestrel runtime, no C++. It proves a ground station needs nothing but idl/.
add_executable(kestrel_c_listener c_listener.c)
target_link_libraries(kestrel_c_listener PRIVATE kestrel_msgs CycloneDDS::ddsc)

if(TARGET kestrel_mcap)
  kestrel_test(ros2_wire_test SOURCES ros2_wire_test.cpp DEPS kestrel_rt kestrel_mcap)
endif()

if(TARGET kestrel_octomap_mapper_component)
  kestrel_test(mapper_integration_test
    SOURCES mapper_integration_test.cpp process_util.cpp
    DEPS kestrel_rt kestrel_rt_convert kestrel_octomap_mapper kestrel_octomap_mapper_msgs
    TIMEOUT 240)
  add_dependencies(mapper_integration_test kestrel)
endif()

if(TARGET kestrel_stereo_sim_component)
  kestrel_test(sim_camera_integration_test
    SOURCES sim_camera_integration_test.cpp process_util.cpp
    DEPS kestrel_rt kestrel_rt_convert kestrel_stereo_sim
    TIMEOUT 300)
  add_dependencies(sim_camera_integration_test kestrel)
endif()

if(TARGET kestrel_dstar_planner_component)
  # dstar_planner component in a real `kestrel launch` process; this process plays mapper,
  # odometry and operator (`kestrel goal`).
  kestrel_test(planner_integration_test
    SOURCES planner_integration_test.cpp process_util.cpp
    DEPS kestrel_rt kestrel_rt_convert kestrel_octomap_mapper kestrel_octomap_mapper_msgs kestrel_dstar_planner
    TIMEOUT 240)
  add_dependencies(planner_integration_test kestrel)
endif()

if(TARGET kestrel_stereo_depth_component)
  # stereo_depth component in a real `kestrel launch` process; this process plays the camera.
  kestrel_test(stereo_depth_integration_test
    SOURCES stereo_depth_integration_test.cpp process_util.cpp
    DEPS kestrel_rt kestrel_rt_convert kestrel_stereo_depth
    TIMEOUT 240)
  add_dependencies(stereo_depth_integration_test kestrel)
endif()

if(TARGET kestrel_stereo_odometry_component AND TARGET kestrel_stereo_sim)
  # stereo_odometry component in a real `kestrel launch` process; this process plays the camera
  # (frames rendered along experiment1's trajectory, lockstep) and checks /odom and /tf.
  kestrel_test(odometry_integration_test
    SOURCES odometry_integration_test.cpp camera_player.cpp process_util.cpp
    DEPS kestrel_rt kestrel_rt_convert kestrel_stereo_odometry kestrel_stereo_sim
    TIMEOUT 240)
  add_dependencies(odometry_integration_test kestrel)
endif()

if(TARGET kestrel_recorder_cli AND TARGET kestrel_demo_components)
  # `kestrel record` / `kestrel play` against demo_source / demo_sink in real launches.
  # With the mission components it also records a live mapper and replays into a mapper alone.
  kestrel_test(record_play_integration_test
    SOURCES record_play_test.cpp process_util.cpp
    DEPS kestrel_rt kestrel_mcap nlohmann_json::nlohmann_json
    TIMEOUT 300)
  add_dependencies(record_play_integration_test kestrel)
  if(TARGET kestrel_stereo_sim_component AND TARGET kestrel_stereo_depth_component AND
     TARGET kestrel_stereo_odometry_component AND TARGET kestrel_octomap_mapper_component)
    target_link_libraries(record_play_integration_test PRIVATE kestrel_octomap_mapper)
    target_compile_definitions(record_play_integration_test PRIVATE KESTREL_HAVE_MISSION_COMPONENTS=1)
  endif()
endif()

if(TARGET kestrel_datasets_component)
  # `kestrel dataset play` in a child process; this process subscribes, acknowledges (lockstep)
  # and checks frames, stamps, calibration and ground truth against the EuRoC excerpt.
  kestrel_test(dataset_player_integration_test
    SOURCES dataset_player_integration_test.cpp process_util.cpp
    DEPS kestrel_rt kestrel_rt_convert kestrel_datasets
    TIMEOUT 240)
  add_dependencies(dataset_player_integration_test kestrel)
endif()

if(TARGET kestrel_graph_slam_component AND TARGET kestrel_stereo_sim)
  # graph_slam component in a real `kestrel launch` process; this process plays the camera
  # (frames rendered along four_trees' trajectory, lockstep on /slam/pose) and checks
  # /slam/pose, /tf (map -> odom), /slam/graph, timings and a corrupt frame.
  kestrel_test(slam_integration_test
    SOURCES slam_integration_test.cpp camera_player.cpp process_util.cpp
    DEPS kestrel_rt kestrel_rt_convert kestrel_stereo_sim
    TIMEOUT 240)
  add_dependencies(slam_integration_test kestrel)
endif()

if(TARGET kestrel_ground_live)
  find_package(websocketpp REQUIRED)
  # `kestrel ground` live mode fed by DDS publishers in the test process; checked over HTTP/WebSocket.
  kestrel_test(ground_live_integration_test
    SOURCES ground_live_test.cpp process_util.cpp
    DEPS kestrel_rt kestrel_octomap_mapper kestrel_octomap_mapper_msgs kestrel_ground websocketpp::websocketpp
    TIMEOUT 120)
  target_compile_definitions(ground_live_integration_test PRIVATE ASIO_STANDALONE)
  add_dependencies(ground_live_integration_test kestrel)
endif()

if(TARGET kestrel_mission_component AND TARGET kestrel_dstar_planner_component AND TARGET kestrel_stereo_sim_component
   AND TARGET kestrel_stereo_odometry_component AND TARGET kestrel_stereo_depth_component)
  # The closed-loop mission over DDS (docs/missions.md): one- vs multi-process lockstep runs,
  # faults (SIGKILL/SIGSTOP) and a multi-host run in network namespaces. Each flies ci_iron_tank.
  add_library(kestrel_mission_test_util STATIC mission_util.cpp process_util.cpp)
  target_link_libraries(kestrel_mission_test_util PUBLIC GTest::gtest nlohmann_json::nlohmann_json)
  kestrel_test(mission_compose_test SOURCES mission_compose_test.cpp DEPS kestrel_mission_test_util
               TIMEOUT 1800 LABELS long)
  kestrel_test(mission_faults_test SOURCES mission_faults_test.cpp
               DEPS kestrel_mission_test_util kestrel_rt kestrel_rt_convert TIMEOUT 1200 LABELS long)
  kestrel_test(mission_netns_test SOURCES mission_netns_test.cpp DEPS kestrel_mission_test_util
               TIMEOUT 1200 LABELS long)
  # Without root or iproute2 its one case skips: report that as skipped, not as a pass.
  set_tests_properties(mission_netns_test PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
  add_dependencies(mission_compose_test kestrel)
  add_dependencies(mission_faults_test kestrel)
  add_dependencies(mission_netns_test kestrel)
  if(TARGET kestrel_security_cli)
    # ~20 s on an idle machine: part of the default test run.
    kestrel_test(security_mission_test SOURCES security_mission_test.cpp DEPS kestrel_mission_test_util
                 TIMEOUT 900)
    add_dependencies(security_mission_test kestrel)
  endif()
endif()

if(TARGET kestrel_security_cli AND TARGET kestrel_dstar_planner_component)
  # `kestrel security init` + a secured `kestrel launch` process probed by unsecured, viewer and
  # operator participants in separate processes.
  kestrel_test(security_integration_test
    SOURCES security_integration_test.cpp process_util.cpp
    DEPS kestrel_common
    TIMEOUT 240)
  add_dependencies(security_integration_test kestrel)
endif()

if(TARGET kestrel_stereo_sim AND TARGET kestrel_stereo_depth)
  # Kestrel's default SGM on rendered pairs of every shipped world vs the renderer's exact depth.
  kestrel_test(sim_depth_accuracy_test SOURCES sim_depth_accuracy_test.cpp
               DEPS kestrel_stereo_sim kestrel_stereo_depth TIMEOUT 300)
endif()
