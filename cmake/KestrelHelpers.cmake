# Small helpers shared by every component folder.
#
#   kestrel_library(NAME SOURCES ... [DEPS ...])
#       A pure algorithm library: STATIC, public headers in <folder>/include.
#   kestrel_plugin(NAME SOURCES ... [DEPS ...])
#       An OBJECT library holding self-registering code (components, CLI commands).
#       Object libraries are never dropped by the linker, so static registration works.
#       Every plugin is linked into build/bin/kestrel automatically.
#   kestrel_test(NAME SOURCES ... [DEPS ...] [LABELS ...])
#       A GoogleTest executable registered with CTest (working directory = repo root,
#       so tests reach ../shared/data as documented).

set_property(GLOBAL PROPERTY KESTREL_PLUGINS "")
# Every test gets its own DDS domain id (and the loopback-only Cyclone config), so
# `ctest -j2` never cross-talks and nothing leaves the host. Two build directories number their
# tests alike: running the same test in both at once (a sanitizer build next to the plain one)
# would share a domain, so each gives its tests a different base (tools/sanitize.sh does).
set(KESTREL_TEST_DOMAIN_BASE 100 CACHE STRING "DDS domain id of the first test (ids wrap from 232 to 1)")
set_property(GLOBAL PROPERTY KESTREL_NEXT_TEST_DOMAIN ${KESTREL_TEST_DOMAIN_BASE})

function(kestrel_warnings target)
  target_compile_options(${target} PRIVATE
    $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wno-unused-parameter -Wno-missing-field-initializers>)
endfunction()

function(kestrel_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC ${ARG_DEPS})
  kestrel_warnings(${name})
endfunction()

function(kestrel_plugin name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} OBJECT ${ARG_SOURCES})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS})
  kestrel_warnings(${name})
  set_property(GLOBAL APPEND PROPERTY KESTREL_PLUGINS ${name})
endfunction()

function(kestrel_test name)
  if(NOT KESTREL_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main Threads::Threads)
  kestrel_warnings(${name})
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  # Timeouts are sized for Release; instrumented code runs several times slower (and the
  # sanitizer runs are niced on a shared machine), which is not a finding.
  if(KESTREL_SANITIZE)
    math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * ${KESTREL_SANITIZE_TIMEOUT_FACTOR}")
  endif()
  kestrel_allocate_test_domain(domain)
  set_tests_properties(${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT}
    ENVIRONMENT "KESTREL_SOURCE_DIR=${CMAKE_SOURCE_DIR};KESTREL_BINARY_DIR=${CMAKE_BINARY_DIR};KESTREL_BIN=${CMAKE_BINARY_DIR}/bin/kestrel;KESTREL_DOMAIN_ID=${domain};CYCLONEDDS_URI=file://${CMAKE_SOURCE_DIR}/config/cyclonedds/loopback.xml")
  if(ARG_LABELS)
    set_tests_properties(${name} PROPERTIES LABELS "${ARG_LABELS}")
  endif()
endfunction()

function(kestrel_setup_sanitizers)
  if(KESTREL_SANITIZE STREQUAL "address")
    add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
    add_link_options(-fsanitize=address,undefined)
    # Eigen stops trusting malloc's 16-byte alignment when it sees __SANITIZE_ADDRESS__ and then
    # frees through handmade_aligned_free, which reads an offset byte in front of the block. Ceres
    # is not instrumented and allocates its Eigen matrices with plain malloc, so any matrix
    # that crosses into our code (ceres::GradientChecker::ProbeResults in pose_graph_test) is freed
    # at the wrong address: a heap-buffer-overflow that exists only in this build. ASan's malloc is
    # 16-byte aligned on x86-64 (the uninstrumented libraries in the same process rely on it too),
    # so tell Eigen what the libraries already assume and keep one allocation ABI in the process.
    add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
  elseif(KESTREL_SANITIZE STREQUAL "thread")
    add_compile_options(-fsanitize=thread)
    add_link_options(-fsanitize=thread)
  endif()
endfunction()

# Next free DDS domain id for a test (100..230, wrapping).
function(kestrel_allocate_test_domain out_var)
  get_property(d GLOBAL PROPERTY KESTREL_NEXT_TEST_DOMAIN)
  math(EXPR next "${d} + 1")
  if(next GREATER 232)
    set(next 1)
  endif()
  set_property(GLOBAL PROPERTY KESTREL_NEXT_TEST_DOMAIN ${next})
  set(${out_var} ${d} PARENT_SCOPE)
endfunction()
