# Stereo visual odometry (libviso2-style) on top of kestrel_features. Pure library, no DDS.
kestrel_library(kestrel_stereo_odometry
  SOURCES src/motion_estimator.cpp src/kalman.cpp src/stereo_odometry.cpp src/trajectory_metrics.cpp
  DEPS kestrel_features kestrel_common Eigen3::Eigen)

kestrel_plugin(kestrel_stereo_odometry_cli SOURCES src/cli/odometry_command.cpp
  DEPS kestrel_stereo_odometry nlohmann_json::nlohmann_json)

kestrel_test(stereo_odometry_test
  SOURCES test/motion_estimator_test.cpp test/kalman_test.cpp test/stereo_odometry_test.cpp
  DEPS kestrel_stereo_odometry)

# DDS adapter (registered component type `stereo_odometry`); only when the runtime and the
# rectifier (kestrel_stereo_depth) are built.
if(TARGET kestrel_rt_convert AND TARGET kestrel_stereo_depth)
  kestrel_plugin(kestrel_stereo_odometry_component
    SOURCES src/component/stereo_odometry_component.cpp
    DEPS kestrel_stereo_odometry kestrel_stereo_depth kestrel_rt_convert)
endif()
