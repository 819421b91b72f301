# kestrel_mcap: MCAP recording format (writer + indexed/recovering reader), no DDS.
find_package(PkgConfig REQUIRED)
pkg_check_modules(KESTREL_ZSTD REQUIRED IMPORTED_TARGET libzstd)

kestrel_library(kestrel_mcap
  SOURCES src/mcap_codec.cpp src/mcap_writer.cpp src/mcap_reader.cpp
  DEPS kestrel_common PkgConfig::KESTREL_ZSTD)

kestrel_plugin(kestrel_mcap_cli
  SOURCES src/cli/mcap_command.cpp src/cli/mcap_bench.cpp
  DEPS kestrel_mcap nlohmann_json::nlohmann_json)

kestrel_test(mcap_test SOURCES test/mcap_test.cpp DEPS kestrel_mcap)

# Conformance: the reference JavaScript reader (@mcap/core) reads a Kestrel-written file.
# Skipped (exit 77) when node or the npm module is missing (run `npm ci` in test/node).
if(KESTREL_BUILD_TESTS)
  add_executable(mcap_write_sample test/write_sample.cpp)
  target_link_libraries(mcap_write_sample PRIVATE kestrel_mcap nlohmann_json::nlohmann_json)
  kestrel_warnings(mcap_write_sample)
  add_test(NAME mcap_node_conformance
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test/node/run_conformance.sh
            $<TARGET_FILE:mcap_write_sample> ${CMAKE_CURRENT_BINARY_DIR}/conformance
            ${CMAKE_CURRENT_SOURCE_DIR}/../../../shared/data/mcap/nav2_turtlebot.mcap
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(mcap_node_conformance PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
  find_program(KESTREL_NPM npm)
  if(KESTREL_NPM)
    set(MCAP_NODE ${CMAKE_CURRENT_SOURCE_DIR}/test/node)
    add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/mcap-node-deps.stamp
      COMMAND sh ${MCAP_NODE}/install.sh
      COMMAND ${CMAKE_COMMAND} -E touch ${CMAKE_CURRENT_BINARY_DIR}/mcap-node-deps.stamp
      DEPENDS ${MCAP_NODE}/package.json ${MCAP_NODE}/package-lock.json ${MCAP_NODE}/install.sh
      COMMENT "recorder: npm ci @mcap/core for the conformance test (if needed)")
    add_custom_target(kestrel_mcap_node_deps ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/mcap-node-deps.stamp)
  endif()
endif()
