# kestrel_common: logging, errors, CLI registry, parameters, calibration (no DDS).
kestrel_library(kestrel_common
  SOURCES
    src/common/cli.cpp
    src/common/error.cpp
    src/common/log.cpp
    src/common/parameters.cpp
    src/common/progress.cpp
    src/common/stereo_calibration.cpp
    src/common/trajectory_io.cpp
  DEPS yaml-cpp nlohmann_json::nlohmann_json Eigen3::Eigen Threads::Threads)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/rt)
  file(GLOB KESTREL_RT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/rt/*.cpp)
  if(KESTREL_RT_SOURCES)
    kestrel_library(kestrel_rt SOURCES ${KESTREL_RT_SOURCES}
      DEPS kestrel_common kestrel_msgs CycloneDDS::ddsc Threads::Threads)
  endif()
endif()

file(GLOB KESTREL_COMMON_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test/common_*_test.cpp)
if(KESTREL_COMMON_TESTS)
  kestrel_test(common_test SOURCES ${KESTREL_COMMON_TESTS} DEPS kestrel_common)
endif()
if(TARGET kestrel_rt)
  file(GLOB KESTREL_RT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test/rt_*_test.cpp)
  kestrel_test(rt_test SOURCES ${KESTREL_RT_TESTS} DEPS kestrel_rt)
endif()
if(TARGET kestrel_rt)
  # Message <-> cv::Mat / Eigen / calibration conversions for component adapters.
  kestrel_library(kestrel_rt_convert SOURCES src/convert/convert.cpp DEPS kestrel_rt opencv_core opencv_imgproc Eigen3::Eigen)
endif()
if(TARGET rt_test)
  find_program(VALGRIND_PROGRAM valgrind)
  if(VALGRIND_PROGRAM)
    # RAII check of the runtime: no leaks and no memory errors in Kestrel code under memcheck.
    add_test(NAME rt_test_valgrind
             COMMAND ${VALGRIND_PROGRAM} --leak-check=full --errors-for-leak-kinds=definite,indirect
                     --error-exitcode=9 --suppressions=${CMAKE_SOURCE_DIR}/tools/valgrind/cyclonedds.supp
                     $<TARGET_FILE:rt_test>
             WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
    kestrel_allocate_test_domain(vg_domain)
    set_tests_properties(rt_test_valgrind PROPERTIES LABELS "valgrind;long" TIMEOUT 600
      ENVIRONMENT "KESTREL_DOMAIN_ID=${vg_domain};CYCLONEDDS_URI=file://${CMAKE_SOURCE_DIR}/config/cyclonedds/loopback.xml")
  endif()
endif()
