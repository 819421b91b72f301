# Stereo depth: calibration, rectification, disparity (BM SAD/SSD/NCC, SGM), point clouds.
kestrel_library(kestrel_stereo_depth
  SOURCES
    src/kernels.cpp
    src/disparity.cpp
    src/image_io.cpp
    src/evaluation.cpp
    src/rectifier.cpp
    src/point_cloud.cpp
    src/stereo_depth.cpp
    src/calibration.cpp
  DEPS kestrel_common ${OpenCV_LIBS} Threads::Threads)
target_include_directories(kestrel_stereo_depth PUBLIC ${OpenCV_INCLUDE_DIRS})

file(GLOB KESTREL_STEREO_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cli/*.cpp)
if(KESTREL_STEREO_CLI_SOURCES)
  kestrel_plugin(kestrel_stereo_depth_cli SOURCES ${KESTREL_STEREO_CLI_SOURCES}
                 DEPS kestrel_stereo_depth nlohmann_json::nlohmann_json)
endif()

file(GLOB KESTREL_STEREO_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test/*_test.cpp)
if(KESTREL_STEREO_TESTS)
  kestrel_test(stereo_depth_test SOURCES ${KESTREL_STEREO_TESTS} DEPS kestrel_stereo_depth)
endif()

# Needs the EuRoC reader of components/datasets (built when that folder is in the build).
if(TARGET kestrel_datasets)
  kestrel_test(stereo_depth_euroc_test SOURCES test/euroc/euroc_rectify_test.cpp
               DEPS kestrel_stereo_depth kestrel_datasets)
endif()

# DDS adapter (registered component type `stereo_depth`); only when the runtime is built.
if(TARGET kestrel_rt_convert)
  kestrel_plugin(kestrel_stereo_depth_component
    SOURCES src/component/stereo_depth_component.cpp
    DEPS kestrel_stereo_depth kestrel_rt_convert)
endif()
