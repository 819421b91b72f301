# V4L2 stereo capture (two UVC cameras or one side-by-side device) and the time-stamp
# StereoPairer. Pure library (no DDS); implements kestrel::datasets::StereoSource.
kestrel_library(kestrel_stereo_camera
  SOURCES
    src/stereo_pairer.cpp
    src/v4l2_camera.cpp
  DEPS kestrel_datasets kestrel_common opencv_core opencv_imgcodecs)

kestrel_test(stereo_camera_test
  SOURCES
    test/stereo_pairer_test.cpp
    test/v4l2_camera_test.cpp
  DEPS kestrel_stereo_camera)

kestrel_plugin(kestrel_stereo_camera_cli SOURCES src/cli/camera_command.cpp
               DEPS kestrel_stereo_camera nlohmann_json::nlohmann_json)
