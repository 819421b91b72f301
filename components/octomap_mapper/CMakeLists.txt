# OctoMap 3D occupancy mapping: Kestrel's fast identical insertion, moving-object clearing,
# keyframe re-integration, octree deltas/replicas, persistence, pictures, scoring.
kestrel_library(kestrel_octomap_mapper
  SOURCES src/fast_integrator.cpp src/octree_delta.cpp src/map_io.cpp src/mapper.cpp
          src/map_evaluation.cpp src/map_render.cpp src/synthetic_scene.cpp
  DEPS kestrel_common ${OCTOMAP_LIBRARIES} opencv_core opencv_imgproc Eigen3::Eigen
       nlohmann_json::nlohmann_json Threads::Threads)
target_include_directories(kestrel_octomap_mapper PUBLIC ${OCTOMAP_INCLUDE_DIRS})

kestrel_plugin(kestrel_octomap_mapper_cli
  SOURCES src/cli/map_commands.cpp src/cli/bench_map_command.cpp
  DEPS kestrel_octomap_mapper opencv_imgcodecs)

# Split so each test executable stays well under a minute on the loaded 2-core machine.
kestrel_test(octomap_mapper_integrator_test SOURCES test/fast_integrator_test.cpp DEPS kestrel_octomap_mapper)
kestrel_test(octomap_mapper_stereo_test SOURCES test/fast_integrator_stereo_test.cpp DEPS kestrel_octomap_mapper)
kestrel_test(octomap_mapper_test
  SOURCES test/delta_test.cpp test/map_io_test.cpp test/mapper_test.cpp test/cli_test.cpp
  DEPS kestrel_octomap_mapper)

# DDS adapter (component `octomap_mapper`) and `kestrel map save`; only when the runtime is built.
if(TARGET kestrel_rt_convert)
  kestrel_library(kestrel_octomap_mapper_msgs SOURCES src/component/map_messages.cpp
                  DEPS kestrel_octomap_mapper kestrel_rt_convert)
  target_include_directories(kestrel_octomap_mapper_msgs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src/component)
  kestrel_plugin(kestrel_octomap_mapper_component
    SOURCES src/component/octomap_mapper_component.cpp src/component/map_save_command.cpp
    DEPS kestrel_octomap_mapper kestrel_octomap_mapper_msgs kestrel_rt_convert)
endif()

# Closed-loop scoring in the simulator (`kestrel map eval`): needs stereo_sim and stereo_depth,
# which are configured after this folder, so test the component list rather than the targets.
if(EXISTS ${CMAKE_SOURCE_DIR}/components/stereo_sim/CMakeLists.txt AND
   EXISTS ${CMAKE_SOURCE_DIR}/components/stereo_depth/CMakeLists.txt AND
   (NOT KESTREL_COMPONENTS OR ("stereo_sim" IN_LIST KESTREL_COMPONENTS AND "stereo_depth" IN_LIST KESTREL_COMPONENTS)))
  kestrel_library(kestrel_octomap_mapper_sim SOURCES src/sim_map_evaluation.cpp
                  DEPS kestrel_octomap_mapper kestrel_stereo_sim kestrel_stereo_depth)
  kestrel_plugin(kestrel_octomap_mapper_sim_cli SOURCES src/cli/map_eval_command.cpp
                 DEPS kestrel_octomap_mapper_sim nlohmann_json::nlohmann_json)
  kestrel_test(octomap_mapper_sim_test SOURCES test/sim_map_evaluation_test.cpp DEPS kestrel_octomap_mapper_sim)
  kestrel_test(octomap_mapper_sim_long_test SOURCES test/sim_map_evaluation_long_test.cpp
               DEPS kestrel_octomap_mapper_sim TIMEOUT 1800 LABELS long)
endif()
