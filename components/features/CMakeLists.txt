# Features: Kestrel's SURF, OpenCV detectors/descriptors behind one interface, matching
# (brute force with SIMD kernels, FLANN, ratio/mutual, rectified-stereo and windowed),
# bucketing, and a small EuRoC/KITTI stereo sequence reader.
kestrel_library(kestrel_features
  SOURCES src/surf.cpp src/features.cpp src/matching.cpp src/stereo_sequence.cpp
  DEPS kestrel_common opencv_core opencv_imgproc opencv_imgcodecs opencv_features2d opencv_flann
       opencv_calib3d Eigen3::Eigen Threads::Threads)

kestrel_plugin(kestrel_features_cli SOURCES src/cli/features_command.cpp
  DEPS kestrel_features nlohmann_json::nlohmann_json)

kestrel_test(features_test
  SOURCES test/surf_test.cpp test/matching_test.cpp test/stereo_sequence_test.cpp
  DEPS kestrel_features)
