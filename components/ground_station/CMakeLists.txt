# kestrel_ground: ground-station HTTP/WebSocket server (websocketpp + standalone ASIO), no DDS.
find_package(websocketpp REQUIRED)

kestrel_library(kestrel_ground
  SOURCES src/ground_server.cpp src/voxel_frame.cpp src/demo_source.cpp
  DEPS kestrel_common nlohmann_json::nlohmann_json websocketpp::websocketpp Threads::Threads)
target_compile_definitions(kestrel_ground PRIVATE ASIO_STANDALONE)

kestrel_plugin(kestrel_ground_cli SOURCES src/cli/ground_command.cpp DEPS kestrel_ground)
target_compile_definitions(kestrel_ground_cli PRIVATE
  KESTREL_GROUND_WEB_ROOT="${CMAKE_CURRENT_SOURCE_DIR}/web")

# Live mode: the DDS binding (needs the runtime and the octomap_mapper message helpers; that
# folder is configured after this one, hence the component-list test instead of if(TARGET)).
if(TARGET kestrel_rt_convert AND (NOT KESTREL_COMPONENTS OR "octomap_mapper" IN_LIST KESTREL_COMPONENTS))
  kestrel_plugin(kestrel_ground_live SOURCES src/live/ground_live.cpp
                 DEPS kestrel_ground kestrel_rt kestrel_octomap_mapper_msgs)
  target_link_libraries(kestrel_ground_cli PUBLIC kestrel_ground_live)
  target_compile_definitions(kestrel_ground_cli PRIVATE KESTREL_GROUND_LIVE=1)
endif()

# The page: three.js + esbuild from npm, bundled into web/dist/app.js (committed, minified, so
# a machine without node still serves it). Rebuilt when node/npm are present and a source changes.
find_program(KESTREL_NPM npm)
find_program(KESTREL_NODE node)
set(GROUND_WEB ${CMAKE_CURRENT_SOURCE_DIR}/web)
if(KESTREL_NPM AND KESTREL_NODE)
  file(GLOB GROUND_WEB_SOURCES CONFIGURE_DEPENDS ${GROUND_WEB}/src/*.js)
  add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web-bundle.stamp
    COMMAND sh ${GROUND_WEB}/build.sh
    COMMAND ${CMAKE_COMMAND} -E touch ${CMAKE_CURRENT_BINARY_DIR}/web-bundle.stamp
    DEPENDS ${GROUND_WEB_SOURCES} ${GROUND_WEB}/package.json ${GROUND_WEB}/package-lock.json ${GROUND_WEB}/build.sh
    WORKING_DIRECTORY ${GROUND_WEB}
    COMMENT "ground_station: npm ci (if needed) + esbuild web/src -> web/dist/app.js")
  add_custom_target(kestrel_ground_web ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/web-bundle.stamp)
endif()

kestrel_test(ground_test SOURCES test/ground_server_test.cpp test/demo_source_test.cpp
             DEPS kestrel_ground websocketpp::websocketpp)

# Browser test: headless Debian chromium via playwright-core against `kestrel ground --demo`.
# Exit 77 (skipped) when node, playwright-core or chromium is missing.
if(KESTREL_BUILD_TESTS)
  add_test(NAME ground_browser
    COMMAND ${CMAKE_COMMAND} -E env KESTREL_BIN=$<TARGET_FILE:kestrel>
            ARTIFACT_DIR=${CMAKE_BINARY_DIR}/test-artifacts/ground
            sh ${CMAKE_CURRENT_SOURCE_DIR}/test/browser/run_browser_test.sh
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(ground_browser PROPERTIES LABELS browser SKIP_RETURN_CODE 77 TIMEOUT 300)

  # The same page against a live mission (tests/integration/launch/ground_mission.yaml): needs the
  # live mode and every pipeline component (configured after this folder, hence the list test).
  set(ground_mission_parts stereo_sim stereo_depth features stereo_odometry octomap_mapper dstar_planner)
  set(ground_mission_ok TRUE)
  foreach(part ${ground_mission_parts})
    if(KESTREL_COMPONENTS AND NOT part IN_LIST KESTREL_COMPONENTS)
      set(ground_mission_ok FALSE)
    endif()
  endforeach()
  if(TARGET kestrel_ground_live AND ground_mission_ok)
    kestrel_allocate_test_domain(ground_mission_domain)
    add_test(NAME ground_browser_mission
      COMMAND ${CMAKE_COMMAND} -E env KESTREL_BIN=$<TARGET_FILE:kestrel>
              ARTIFACT_DIR=${CMAKE_BINARY_DIR}/test-artifacts/ground
              MISSION_LAUNCH=${CMAKE_SOURCE_DIR}/tests/integration/launch/ground_mission.yaml
              KESTREL_DOMAIN_ID=${ground_mission_domain}
              CYCLONEDDS_URI=file://${CMAKE_SOURCE_DIR}/config/cyclonedds/loopback.xml
              sh ${CMAKE_CURRENT_SOURCE_DIR}/test/browser/run_browser_test.sh ground_mission.mjs
      WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
    set_tests_properties(ground_browser_mission PROPERTIES LABELS browser SKIP_RETURN_CODE 77 TIMEOUT 400)
  endif()
endif()
