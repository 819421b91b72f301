# Trajectory evaluation: association, Umeyama alignment, ATE/RPE/KITTI metrics, plots.
kestrel_library(kestrel_evaluation
  SOURCES src/trajectory_metrics.cpp src/trajectory_plot.cpp
  DEPS kestrel_common Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs)
kestrel_plugin(kestrel_evaluation_cli SOURCES src/cli/eval_command.cpp
  DEPS kestrel_evaluation nlohmann_json::nlohmann_json)
kestrel_test(evaluation_test SOURCES test/trajectory_metrics_test.cpp DEPS kestrel_evaluation)
