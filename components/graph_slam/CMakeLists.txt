# Graph SLAM back-end: incremental vocabulary, Bayesian loop closure, PnP verification,
# Ceres pose-graph optimisation, persistence. Pure library (no DDS).
kestrel_library(kestrel_graph_slam
  SOURCES src/pose_graph.cpp src/vocabulary.cpp src/loop_closure.cpp src/graph_slam.cpp src/map_io.cpp
          src/statistics.cpp src/synthetic.cpp
  DEPS kestrel_common Eigen3::Eigen Ceres::ceres opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d
       opencv_flann)
kestrel_plugin(kestrel_graph_slam_cli SOURCES src/cli/slam_commands.cpp
  DEPS kestrel_graph_slam nlohmann_json::nlohmann_json)
# Split so that each CTest entry stays well under 60 s on the shared, loaded machine.
kestrel_test(graph_slam_pose_graph_test SOURCES test/pose_graph_test.cpp DEPS kestrel_graph_slam)
kestrel_test(graph_slam_loop_closure_test SOURCES test/loop_closure_test.cpp DEPS kestrel_graph_slam)
kestrel_test(graph_slam_test SOURCES test/graph_slam_test.cpp DEPS kestrel_graph_slam)
kestrel_test(graph_slam_map_test SOURCES test/graph_slam_map_test.cpp DEPS kestrel_graph_slam)
