# Every topic type, compiled once by idlc (C99) into one static library, kestrel_msgs.
# ROS 2 mirrors keep ROS's module layout (pkg::msg::dds_::Name_) so ROS 2 nodes on Cyclone
# DDS match Kestrel's topics by type name with no bridge; Kestrel-only types live in kestrel::.
file(GLOB_RECURSE KESTREL_IDL_FILES RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/*.idl)
list(SORT KESTREL_IDL_FILES)
set(idl_abs "")
foreach(f ${KESTREL_IDL_FILES})
  list(APPEND idl_abs ${CMAKE_CURRENT_SOURCE_DIR}/${f})
endforeach()
idlc_generate(TARGET kestrel_msgs_gen FILES ${idl_abs}
              BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR}
              INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}
              WARNINGS no-implicit-extensibility)
add_library(kestrel_msgs STATIC)
# idlc_generate makes an INTERFACE target whose sources would be recompiled into every
# consumer; link it privately so the generated C is compiled exactly once, here.
target_link_libraries(kestrel_msgs PRIVATE kestrel_msgs_gen PUBLIC CycloneDDS::ddsc)
target_include_directories(kestrel_msgs PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(kestrel_msgs PROPERTIES LINKER_LANGUAGE C)
