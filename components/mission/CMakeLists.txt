# Closed-loop simulated missions: the whole pipeline in lockstep, scored against ground truth.
kestrel_library(kestrel_mission
  SOURCES src/vehicle.cpp src/path_follower.cpp src/goal_sequence.cpp src/mission.cpp
  DEPS kestrel_common kestrel_stereo_sim kestrel_stereo_depth kestrel_stereo_odometry kestrel_graph_slam kestrel_octomap_mapper
       kestrel_dstar_planner ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
kestrel_plugin(kestrel_mission_cli SOURCES src/mission_command.cpp DEPS kestrel_mission)
kestrel_test(mission_test SOURCES test/vehicle_test.cpp test/goal_sequence_test.cpp test/mission_test.cpp DEPS kestrel_mission TIMEOUT 900)

# DDS adapter: component `vehicle_sim` (vehicle + follower on the estimated pose, mission scoring
# and report.json over DDS; docs/missions.md). Only when the runtime is built.
if(TARGET kestrel_rt_convert)
  kestrel_plugin(kestrel_mission_component SOURCES src/component/vehicle_sim_component.cpp
                 DEPS kestrel_mission kestrel_rt_convert)
endif()
