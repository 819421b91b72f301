# Stereo visual odometry (libviso2-style) on top of kestrel_features. Pure library, no DDS.
kestrel_library(kestrel_stereo_odometry
  SOURCES src/motion_estimator.cpp src/kalman.cpp src/stereo_odometry.cpp src/trajectory_metrics.cpp
          src/resume_state.cpp
  DEPS kestrel_features kestrel_common Eigen3::Eigen)

kestrel_plugin(kestrel_stereo_odometry_cli SOURCES src/cli/odometry_command.cpp
  DEPS kestrel_stereo_odometry nlohmann_json::nlohmann_json)

kestrel_test(stereo_odometry_test
  SOURCES test/motion_estimator_test.cpp test/kalman_test.cpp test/stereo_odometry_test.cpp
          test/resume_state_test.cpp
  DEPS kestrel_stereo_odometry)

# DDS adapter (registered component type `stereo_odometry`); only when the runtime and the
# rectifier (kestrel_stereo_depth) are built.
if(TARGET kestrel_rt_convert AND TARGET kestrel_stereo_depth)
  kestrel_plugin(kestrel_stereo_odometry_component
    SOURCES src/component/stereo_odometry_component.cpp
    DEPS kestrel_stereo_odometry kestrel_stereo_depth kestrel_rt_convert)
endif()

# The VO accuracy trajectories (config/trajectories/vo_*.yaml) are checked against the simulator's worlds;
# only when stereo_sim is part of the build (it is configured after this folder, so test by name).
if(EXISTS ${CMAKE_SOURCE_DIR}/components/stereo_sim AND (NOT KESTREL_COMPONENTS OR "stereo_sim" IN_LIST KESTREL_COMPONENTS))
  kestrel_test(stereo_odometry_sim_test SOURCES test/vo_trajectories_test.cpp test/vo_rendered_world_test.cpp
               DEPS kestrel_stereo_odometry kestrel_stereo_sim)
endif()
