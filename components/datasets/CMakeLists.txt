# Dataset readers (EuRoC ASL, KITTI odometry) behind one StereoSource interface, and
# playback scheduling. Pure library: no DDS. The DDS adapter (component `dataset_player` and
# `kestrel dataset play`) is the separate plugin kestrel_datasets_component below.
kestrel_library(kestrel_datasets
  SOURCES
    src/indexed_stream.cpp
    src/euroc.cpp
    src/kitti.cpp
    src/dataset.cpp
    src/playback_clock.cpp
    src/euroc_writer.cpp
  DEPS kestrel_common opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d Eigen3::Eigen Threads::Threads)

kestrel_plugin(kestrel_datasets_cli SOURCES src/cli/dataset_command.cpp src/cli/bench_command.cpp
               DEPS kestrel_datasets nlohmann_json::nlohmann_json)

kestrel_test(datasets_test
  SOURCES
    test/euroc_test.cpp
    test/kitti_test.cpp
    test/bad_input_test.cpp
    test/playback_clock_test.cpp
    test/euroc_writer_test.cpp
    test/cli_test.cpp
  DEPS kestrel_datasets nlohmann_json::nlohmann_json)

if(TARGET kestrel_rt_convert)
  kestrel_plugin(kestrel_datasets_component
    SOURCES src/component/dataset_player_component.cpp src/component/play_command.cpp
    DEPS kestrel_datasets kestrel_rt_convert)
endif()
