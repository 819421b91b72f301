// Shared by `kestrel record` and `kestrel play`: ROS <-> DDS topic names, the rosbag2
// `offered_qos_profiles` YAML, schema text of Kestrel types (the IDL in idl/, embedded at build
// time) and type-name mapping between MCAP schemas and Kestrel descriptors.
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <string>

#include "kestrel/rt/qos.h"

namespace kestrel::bag {

/// "rt/demo/numbers" -> "/demo/numbers"; names without the rt/ prefix are kept as they are.
std::string ros_name(const std::string& dds_name);
/// "/demo/numbers" or "demo/numbers" -> "rt/demo/numbers"; "rt/x" and "DCPS*" are kept.
std::string dds_name(const std::string& ros_or_dds_name);

/// What a DDS writer offered, as far as recording and replay care.
struct OfferedQos {
  bool reliable = true;
  bool transient_local = false;
  bool keep_all = false;
  int depth = 10;
};
OfferedQos offered_qos(const dds_qos_t* qos);
/// One rosbag2 `offered_qos_profiles` list entry (YAML, "- history: ..." block).
std::string qos_yaml_entry(const OfferedQos& q);
/// The first profile of an `offered_qos_profiles` YAML text; `found` false when it has none.
OfferedQos parse_qos_yaml(const std::string& yaml, bool* found);

/// Descriptor for an MCAP schema name: the DDS name ("nav_msgs::msg::dds_::Odometry_", what
/// `kestrel record` writes) or the ROS 2 name ("nav_msgs/msg/Odometry", what rosbag2 writes).
const dds_topic_descriptor_t* descriptor_for_schema(const std::string& schema_name);

/// OMG IDL text of a Kestrel type: its idl/ file preceded by every file it includes
/// (dependencies first, preprocessor lines removed). Empty when the file is unknown.
std::string idl_text(const std::string& dds_type_name);

/// Types whose first member is `std_msgs::msg::dds_::Header_ header` (so a sample pointer is a
/// Header pointer): publish_time is the header stamp for them.
bool starts_with_header(const std::string& dds_type_name);
/// Header stamp in ns of such a sample (0 if negative).
uint64_t header_stamp_ns(const void* sample);

/// Waits up to `timeout_s` (0 = just polls) for SIGINT/SIGTERM, which the caller has blocked with
/// rt::block_termination_signals(); true when one arrived.
bool wait_for_termination_signal(double timeout_s);

/// Wall clock, ns since the UNIX epoch.
uint64_t wall_ns();

}  // namespace kestrel::bag
