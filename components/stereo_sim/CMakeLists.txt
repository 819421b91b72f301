# kestrel_stereo_sim: synthetic stereo worlds (analytic primitives, procedural textures,
# moving people) and an Embree 3 ray-traced stereo renderer. Pure library, no DDS.
find_package(embree 3 REQUIRED)

kestrel_library(kestrel_stereo_sim
  SOURCES
    src/primitives.cpp
    src/texture.cpp
    src/world.cpp
    src/renderer.cpp
    src/trajectory.cpp
    src/image_io.cpp
    src/sequence_writer.cpp
  DEPS kestrel_common embree opencv_core opencv_imgproc opencv_imgcodecs Eigen3::Eigen Threads::Threads)
target_compile_definitions(kestrel_stereo_sim PRIVATE
  KESTREL_SIM_WORLDS_DIR="${CMAKE_SOURCE_DIR}/config/worlds")

kestrel_plugin(kestrel_stereo_sim_cli
  SOURCES src/cli/sim_commands.cpp src/cli/bench_render_command.cpp
  DEPS kestrel_stereo_sim nlohmann_json::nlohmann_json)

# Split in three executables so each stays well under a minute on the loaded machine.
kestrel_test(stereo_sim_test
  SOURCES test/primitives_test.cpp test/world_test.cpp test/trajectory_test.cpp test/sequence_test.cpp
          test/float_bits_test.cpp
  DEPS kestrel_stereo_sim)
kestrel_test(stereo_sim_render_test SOURCES test/renderer_test.cpp DEPS kestrel_stereo_sim)
kestrel_test(stereo_sim_worlds_test SOURCES test/shipped_worlds_test.cpp DEPS kestrel_stereo_sim)

# DDS adapter (registered component type `sim_camera`); only when the runtime is built.
if(TARGET kestrel_rt_convert)
  kestrel_plugin(kestrel_stereo_sim_component
    SOURCES src/component/sim_camera_component.cpp
    DEPS kestrel_stereo_sim kestrel_rt_convert)
endif()
