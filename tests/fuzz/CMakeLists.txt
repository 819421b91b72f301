# libFuzzer targets for Kestrel's input parsers (docs/reliability.md, "Fuzzing").
#
#   KESTREL_FUZZ=OFF (default, any compiler): every target's LLVMFuzzerTestOneInput is linked
#     with a small replay main() (src/replay_main.cpp) and registered as CTest test
#     fuzz_<name>_replay, which runs corpus/<name>/ and regressions/<name>/ through it.
#   KESTREL_FUZZ=ON (clang only): additionally builds fuzz_<name> libFuzzer executables
#     (-fsanitize=fuzzer,address,undefined). tools/fuzz.sh configures build-fuzz/ with the
#     libraries instrumented too (-fsanitize=fuzzer-no-link,...) and runs every target.
option(KESTREL_FUZZ "Build libFuzzer targets in tests/fuzz (requires clang)" OFF)

if(KESTREL_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "KESTREL_FUZZ=ON needs clang: -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
endif()

set(KESTREL_FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR})
# "<name>/<file>" of every regression input whose bug is still open (first word of each line).
set(KESTREL_FUZZ_OPEN_BUGS "")
# Entries marked [nondeterministic] do not reproduce reliably without ASan: registered DISABLED.
set(KESTREL_FUZZ_FLAKY_BUGS "")
file(STRINGS ${KESTREL_FUZZ_DIR}/regressions/open_bugs.txt open_lines REGEX "^[^# \t]")
foreach(line ${open_lines})
  string(REGEX REPLACE "[ \t].*$" "" entry "${line}")
  list(APPEND KESTREL_FUZZ_OPEN_BUGS ${entry})
  if(line MATCHES "\\[nondeterministic\\]")
    list(APPEND KESTREL_FUZZ_FLAKY_BUGS ${entry})
  endif()
endforeach()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${KESTREL_FUZZ_DIR}/regressions/open_bugs.txt)

# kestrel_fuzz_target(<name> SOURCE <files...> DEPS <libs...> [INCLUDES <dirs...>])
function(kestrel_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "SOURCE;DEPS;INCLUDES" ${ARGN})
  foreach(dep ${ARG_DEPS})
    if(NOT TARGET ${dep})
      message(STATUS "tests/fuzz: skipping fuzz_${name} (${dep} not built)")
      return()
    endif()
  endforeach()
  if(KESTREL_FUZZ)
    add_executable(fuzz_${name} ${ARG_SOURCE})
    target_include_directories(fuzz_${name} PRIVATE ${KESTREL_FUZZ_DIR}/src ${ARG_INCLUDES})
    target_link_libraries(fuzz_${name} PRIVATE ${ARG_DEPS})
    target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined
                           -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
    kestrel_warnings(fuzz_${name})
    set_property(GLOBAL APPEND PROPERTY KESTREL_FUZZ_TARGETS fuzz_${name})
  endif()
  if(KESTREL_BUILD_TESTS)
    add_executable(fuzz_${name}_replay ${ARG_SOURCE} ${KESTREL_FUZZ_DIR}/src/replay_main.cpp)
    target_include_directories(fuzz_${name}_replay PRIVATE ${KESTREL_FUZZ_DIR}/src ${ARG_INCLUDES})
    target_link_libraries(fuzz_${name}_replay PRIVATE ${ARG_DEPS})
    kestrel_warnings(fuzz_${name}_replay)
    # Regressions listed in regressions/open_bugs.txt reproduce a bug that is not fixed yet:
    # each gets its own test fuzz_<name>_open_<file> (replay --expect-failure: it passes while
    # the bug is there; when it starts failing the bug is fixed — delete its line there).
    file(GLOB regressions CONFIGURE_DEPENDS ${KESTREL_FUZZ_DIR}/regressions/${name}/*)
    set(fixed "")
    foreach(f ${regressions})
      get_filename_component(base ${f} NAME)
      if(base MATCHES "^\\.")
        continue()
      endif()
      if("${name}/${base}" IN_LIST KESTREL_FUZZ_OPEN_BUGS)
        add_test(NAME fuzz_${name}_open_${base} COMMAND fuzz_${name}_replay --expect-failure ${f}
                 WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
        set_tests_properties(fuzz_${name}_open_${base} PROPERTIES TIMEOUT 120
                             LABELS "fuzz;fuzz_open")
        if("${name}/${base}" IN_LIST KESTREL_FUZZ_FLAKY_BUGS)
          set_tests_properties(fuzz_${name}_open_${base} PROPERTIES DISABLED TRUE)
        endif()
      else()
        list(APPEND fixed ${f})
      endif()
    endforeach()
    add_test(NAME fuzz_${name}_replay
             COMMAND fuzz_${name}_replay ${KESTREL_FUZZ_DIR}/corpus/${name} ${fixed}
             WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
    set_tests_properties(fuzz_${name}_replay PROPERTIES TIMEOUT 120 LABELS fuzz)
  endif()
endfunction()

kestrel_fuzz_target(parameters SOURCE src/fuzz_parameters.cpp DEPS kestrel_common)
kestrel_fuzz_target(calibration SOURCE src/fuzz_calibration.cpp DEPS kestrel_common)
kestrel_fuzz_target(trajectory SOURCE src/fuzz_trajectory.cpp DEPS kestrel_common)
kestrel_fuzz_target(euroc SOURCE src/fuzz_euroc.cpp DEPS kestrel_datasets)
kestrel_fuzz_target(mcap SOURCE src/fuzz_mcap.cpp DEPS kestrel_mcap)
kestrel_fuzz_target(octree_delta SOURCE src/fuzz_octree_delta.cpp DEPS kestrel_octomap_mapper)
kestrel_fuzz_target(cdr SOURCE src/fuzz_cdr.cpp DEPS kestrel_rt)
kestrel_fuzz_target(kitti SOURCE src/fuzz_kitti.cpp DEPS kestrel_datasets)
# The launcher is an executable: its loader source is compiled into the target.
kestrel_fuzz_target(launch_file SOURCE src/fuzz_launch_file.cpp ${CMAKE_SOURCE_DIR}/launcher/src/launch_file.cpp
                    DEPS kestrel_rt INCLUDES ${CMAKE_SOURCE_DIR}/launcher/src)

# Seed generator for the corpus (see src/make_seeds.cpp); not a test.
if(KESTREL_BUILD_TESTS AND TARGET kestrel_mcap AND TARGET kestrel_octomap_mapper AND TARGET kestrel_rt)
  add_executable(fuzz_make_seeds src/make_seeds.cpp)
  target_link_libraries(fuzz_make_seeds PRIVATE kestrel_mcap kestrel_octomap_mapper kestrel_rt Eigen3::Eigen)
  kestrel_warnings(fuzz_make_seeds)
endif()
