# 3D D* Lite planning on the occupancy map (thesis chapter 5): pure library, CLI, tests.
kestrel_library(kestrel_dstar_planner
  SOURCES src/grid.cpp src/search.cpp src/smoothing.cpp src/planner.cpp src/movingai.cpp src/octree_io.cpp
          src/octree_changes.cpp
  DEPS kestrel_common Eigen3::Eigen ${OCTOMAP_LIBRARIES})
target_include_directories(kestrel_dstar_planner PUBLIC ${OCTOMAP_INCLUDE_DIRS})

kestrel_plugin(kestrel_dstar_planner_cli
  SOURCES src/cli/plan_command.cpp src/cli/bench_movingai_command.cpp src/cli/bench_planner_command.cpp
          src/cli/ompl_compare.cpp
  DEPS kestrel_dstar_planner nlohmann_json::nlohmann_json)
# OMPL (libompl-dev) is only the comparison baseline of `kestrel bench planner`. Its CMake config
# lists Boost .so dev links that Debian's libompl-dev does not pull in, so link libompl directly
# (it carries its own runtime dependencies).
find_path(KESTREL_OMPL_INCLUDE_DIR ompl/geometric/SimpleSetup.h PATH_SUFFIXES ompl-1.5 ompl-1.6 ompl)
find_library(KESTREL_OMPL_LIBRARY NAMES ompl)
if(KESTREL_OMPL_INCLUDE_DIR AND KESTREL_OMPL_LIBRARY)
  target_compile_definitions(kestrel_dstar_planner_cli PRIVATE KESTREL_HAVE_OMPL=1)
  target_include_directories(kestrel_dstar_planner_cli SYSTEM PRIVATE ${KESTREL_OMPL_INCLUDE_DIR})
  target_link_libraries(kestrel_dstar_planner_cli PUBLIC ${KESTREL_OMPL_LIBRARY})
else()
  message(STATUS "dstar_planner: OMPL not found, `kestrel bench planner` skips the OMPL comparison")
endif()

kestrel_test(dstar_planner_core_test
  SOURCES test/heap_test.cpp test/grid_test.cpp test/search_test.cpp test/smoothing_test.cpp
  DEPS kestrel_dstar_planner)
kestrel_test(dstar_planner_facade_test SOURCES test/planner_test.cpp test/octree_changes_test.cpp DEPS kestrel_dstar_planner)
kestrel_test(dstar_planner_movingai_test SOURCES test/movingai_test.cpp DEPS kestrel_dstar_planner)
kestrel_test(dstar_planner_cli_test SOURCES test/cli_test.cpp DEPS kestrel_common nlohmann_json::nlohmann_json)

# The DDS adapter (component `dstar_planner`) and `kestrel goal`; needs the runtime and the
# mapper library (octree snapshots/deltas), which is added after this folder (alphabetical order).
if(TARGET kestrel_rt_convert AND (NOT KESTREL_COMPONENTS OR "octomap_mapper" IN_LIST KESTREL_COMPONENTS))
  kestrel_plugin(kestrel_dstar_planner_component
    SOURCES src/component/dstar_planner_component.cpp src/component/goal_command.cpp
    DEPS kestrel_dstar_planner kestrel_octomap_mapper kestrel_octomap_mapper_msgs kestrel_rt_convert)
endif()
