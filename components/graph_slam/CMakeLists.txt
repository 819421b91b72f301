# Graph SLAM back-end: incremental vocabulary, Bayesian loop closure, PnP verification,
# Ceres pose-graph optimisation, persistence. Pure library (no DDS).
kestrel_library(kestrel_graph_slam
  SOURCES src/pose_graph.cpp src/vocabulary.cpp src/loop_closure.cpp src/graph_slam.cpp src/loop_consistency.cpp src/map_io.cpp
          src/statistics.cpp src/synthetic.cpp
  DEPS kestrel_common Eigen3::Eigen Ceres::ceres opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d
       opencv_flann)
kestrel_plugin(kestrel_graph_slam_cli SOURCES src/cli/slam_commands.cpp
  DEPS kestrel_graph_slam nlohmann_json::nlohmann_json)
# Split so that each CTest entry stays well under 60 s on the shared, loaded machine.
kestrel_test(graph_slam_pose_graph_test SOURCES test/pose_graph_test.cpp DEPS kestrel_graph_slam)
kestrel_test(graph_slam_loop_closure_test SOURCES test/loop_closure_test.cpp DEPS kestrel_graph_slam)
kestrel_test(graph_slam_test SOURCES test/graph_slam_test.cpp DEPS kestrel_graph_slam)
kestrel_test(graph_slam_consistency_test SOURCES test/loop_consistency_test.cpp DEPS kestrel_graph_slam)
kestrel_test(graph_slam_trees_test SOURCES test/graph_slam_trees_test.cpp DEPS kestrel_graph_slam)
kestrel_test(graph_slam_map_test SOURCES test/graph_slam_map_test.cpp DEPS kestrel_graph_slam)
# `kestrel slam run` needs the VO, the dataset readers, the rectifier and the evaluation library.
# Those folders are configured after this one (alphabetical order), so the target is created
# at the end of the top-level directory, when every library target is known.
set(KESTREL_GRAPH_SLAM_DIR ${CMAKE_CURRENT_SOURCE_DIR} CACHE INTERNAL "graph_slam source folder")
function(kestrel_graph_slam_add_run_cli)
  if(TARGET kestrel AND TARGET kestrel_stereo_odometry AND TARGET kestrel_datasets
     AND TARGET kestrel_stereo_depth AND TARGET kestrel_evaluation)
    add_library(kestrel_graph_slam_run_cli OBJECT ${KESTREL_GRAPH_SLAM_DIR}/src/cli/slam_run_command.cpp)
    target_link_libraries(kestrel_graph_slam_run_cli PUBLIC kestrel_graph_slam kestrel_stereo_odometry
      kestrel_datasets kestrel_stereo_depth kestrel_evaluation nlohmann_json::nlohmann_json)
    kestrel_warnings(kestrel_graph_slam_run_cli)
    target_link_libraries(kestrel PRIVATE kestrel_graph_slam_run_cli)
  endif()
  # Loop precision on a rendered sequence: renderer -> VO -> SLAM in one process (~30 s idle).
  if(TARGET kestrel_stereo_odometry AND TARGET kestrel_stereo_sim)
    kestrel_test(graph_slam_rendered_test SOURCES ${KESTREL_GRAPH_SLAM_DIR}/test/graph_slam_rendered_test.cpp
      DEPS kestrel_graph_slam kestrel_stereo_odometry kestrel_stereo_sim)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL kestrel_graph_slam_add_run_cli)

# DDS adapter (registered component type `graph_slam`, src/component/): its own VO front end
# needs stereo_odometry (+ features) and the rectifier (stereo_depth). The OBJECT library is
# declared here, so tests/integration sees the target and kestrel links it; the libraries of
# the later folders are linked by a deferred call once they exist.
set(KESTREL_GRAPH_SLAM_COMPONENT_ENABLED TRUE)
foreach(dep stereo_odometry stereo_depth features)
  if(NOT EXISTS ${CMAKE_SOURCE_DIR}/components/${dep}/CMakeLists.txt OR
     (KESTREL_COMPONENTS AND NOT dep IN_LIST KESTREL_COMPONENTS))
    set(KESTREL_GRAPH_SLAM_COMPONENT_ENABLED FALSE)
  endif()
endforeach()
if(KESTREL_GRAPH_SLAM_COMPONENT_ENABLED AND TARGET kestrel_rt_convert)
  kestrel_plugin(kestrel_graph_slam_component SOURCES src/component/graph_slam_component.cpp
    DEPS kestrel_graph_slam kestrel_rt_convert)
  function(kestrel_graph_slam_link_component)
    target_link_libraries(kestrel_graph_slam_component PUBLIC kestrel_stereo_odometry kestrel_stereo_depth)
  endfunction()
  cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL kestrel_graph_slam_link_component)
endif()
