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
  set_tests_properties(${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT}
    ENVIRONMENT "KESTREL_SOURCE_DIR=${CMAKE_SOURCE_DIR};KESTREL_BINARY_DIR=${CMAKE_BINARY_DIR};KESTREL_BIN=${CMAKE_BINARY_DIR}/bin/kestrel")
  if(ARG_LABELS)
    set_tests_properties(${name} PROPERTIES LABELS "${ARG_LABELS}")
  endif()
endfunction()

function(kestrel_setup_sanitizers)
  if(KESTREL_SANITIZE STREQUAL "address")
    add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
    add_link_options(-fsanitize=address,undefined)
  elseif(KESTREL_SANITIZE STREQUAL "thread")
    add_compile_options(-fsanitize=thread)
    add_link_options(-fsanitize=thread)
  endif()
endfunction()
