#include "bag_common.h"

#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <utility>

#include "kestrel/rt/msgs.h"

namespace kestrel::bag {

// Generated at configure time from idl/**/*.idl (components/recorder/CMakeLists.txt):
// (path relative to idl/, file text).
extern const std::pair<const char*, const char*> kIdlFiles[];
extern const size_t kIdlFileCount;

std::string ros_name(const std::string& dds) {
  if (dds.rfind("rt/", 0) == 0) return dds.substr(2);
  return dds;
}

std::string dds_name(const std::string& name) {
  if (name.rfind("rt/", 0) == 0 || name.rfind("DCPS", 0) == 0) return name;
  std::string n = name;
  while (!n.empty() && n.front() == '/') n.erase(n.begin());
  return "rt/" + n;
}

OfferedQos offered_qos(const dds_qos_t* qos) {
  OfferedQos q;
  dds_reliability_kind_t rel;
  dds_duration_t block;
  if (qos && dds_qget_reliability(qos, &rel, &block)) q.reliable = rel == DDS_RELIABILITY_RELIABLE;
  dds_durability_kind_t dur;
  if (qos && dds_qget_durability(qos, &dur)) q.transient_local = dur == DDS_DURABILITY_TRANSIENT_LOCAL;
  dds_history_kind_t hist;
  int32_t depth = 1;
  if (qos && dds_qget_history(qos, &hist, &depth)) {
    q.keep_all = hist == DDS_HISTORY_KEEP_ALL;
    q.depth = q.keep_all ? 0 : depth;
  }
  return q;
}

std::string qos_yaml_entry(const OfferedQos& q) {
  // rosbag2 (Humble+) encoding: history 1 keep_last / 2 keep_all; reliability 1 reliable /
  // 2 best_effort; durability 1 transient_local / 2 volatile; "infinite" durations.
  const char* infinite = "\n    sec: 2147483647\n    nsec: 4294967295";
  std::ostringstream os;
  os << "- history: " << (q.keep_all ? 2 : 1) << "\n  depth: " << (q.keep_all ? 0 : q.depth)
     << "\n  reliability: " << (q.reliable ? 1 : 2) << "\n  durability: " << (q.transient_local ? 1 : 2)
     << "\n  deadline:" << infinite << "\n  lifespan:" << infinite << "\n  liveliness: 1"
     << "\n  liveliness_lease_duration:" << infinite << "\n  avoid_ros_namespace_conventions: false\n";
  return os.str();
}

OfferedQos parse_qos_yaml(const std::string& yaml, bool* found) {
  OfferedQos q;
  *found = false;
  // Only the first profile counts: stop at the second "- " list item.
  std::istringstream in(yaml);
  std::string line;
  int items = 0;
  while (std::getline(in, line)) {
    size_t p = line.find_first_not_of(' ');
    if (p == std::string::npos) continue;
    if (line.compare(p, 2, "- ") == 0) {
      if (++items > 1) break;
      p += 2;
    }
    const size_t colon = line.find(':', p);
    if (colon == std::string::npos) continue;
    const std::string key = line.substr(p, colon - p);
    const int value = std::atoi(line.c_str() + colon + 1);
    if (key == "history") {
      q.keep_all = value == 2;
      *found = true;
    } else if (key == "depth") {
      q.depth = value;
    } else if (key == "reliability") {
      q.reliable = value != 2;  // 1 reliable, 2 best effort, 0/3 system default/unknown
      *found = true;
    } else if (key == "durability") {
      q.transient_local = value == 1;
      *found = true;
    }
  }
  if (!q.keep_all && q.depth <= 0) q.depth = 10;
  return q;
}

const dds_topic_descriptor_t* descriptor_for_schema(const std::string& name) {
  if (const auto* d = rt::find_descriptor(name)) return d;
  // "pkg/msg/Name" -> "pkg::msg::dds_::Name_"
  const size_t a = name.find('/');
  const size_t b = a == std::string::npos ? a : name.find('/', a + 1);
  if (b == std::string::npos) return nullptr;
  return rt::find_descriptor(name.substr(0, a) + "::" + name.substr(a + 1, b - a - 1) + "::dds_::" +
                             name.substr(b + 1) + "_");
}

namespace {

const char* find_idl_file(const std::string& rel) {
  for (size_t i = 0; i < kIdlFileCount; ++i)
    if (rel == kIdlFiles[i].first) return kIdlFiles[i].second;
  return nullptr;
}

}  // namespace

std::string idl_text(const std::string& type) {
  // "kestrel::msg::dds_::Ping_" -> "kestrel/msg/Ping.idl"
  std::string rel;
  for (size_t i = 0; i < type.size();) {
    if (type.compare(i, 8, "::dds_::") == 0) {
      rel += '/';
      i += 8;
    } else if (type.compare(i, 2, "::") == 0) {
      rel += '/';
      i += 2;
    } else {
      rel += type[i++];
    }
  }
  if (!rel.empty() && rel.back() == '_') rel.pop_back();
  rel += ".idl";
  std::string out;
  std::set<std::string> done;
  std::function<bool(const std::string&)> add = [&](const std::string& file) {
    if (!done.insert(file).second) return true;
    const char* text = find_idl_file(file);
    if (!text) return false;
    std::istringstream in(text);
    std::string line, body;
    while (std::getline(in, line)) {
      if (line.rfind("#include \"", 0) == 0) {
        const size_t end = line.find('"', 10);
        if (end != std::string::npos) add(line.substr(10, end - 10));
      } else if (line.rfind("#", 0) != 0) {
        body += line + "\n";
      }
    }
    out += "// " + file + "\n" + body;
    return true;
  };
  if (!add(rel)) return "";
  return out;
}

bool starts_with_header(const std::string& type) {
  // Checked against idl/: every Kestrel topic type with a header has it as its first member.
  static const std::set<std::string> kWithHeader = {
      "sensor_msgs::msg::dds_::Image_",          "sensor_msgs::msg::dds_::CameraInfo_",
      "sensor_msgs::msg::dds_::PointCloud2_",    "geometry_msgs::msg::dds_::PoseStamped_",
      "geometry_msgs::msg::dds_::PoseWithCovarianceStamped_",
      "geometry_msgs::msg::dds_::TransformStamped_", "geometry_msgs::msg::dds_::TwistStamped_",
      "nav_msgs::msg::dds_::Odometry_",          "nav_msgs::msg::dds_::Path_",
      "octomap_msgs::msg::dds_::Octomap_",       "kestrel::msg::dds_::StereoFrame_",
      "kestrel::msg::dds_::OctreeDelta_",        "kestrel::msg::dds_::OctreeSnapshot_",
      "kestrel::msg::dds_::PlannerStatus_",      "kestrel::msg::dds_::Graph_",
      "kestrel::msg::dds_::ComponentStats_"};
  return kWithHeader.count(type) > 0;
}

uint64_t header_stamp_ns(const void* sample) {
  const auto* h = static_cast<const std_msgs_msg_dds__Header_*>(sample);
  const int64_t ns = static_cast<int64_t>(h->stamp.sec) * 1000000000LL + static_cast<int64_t>(h->stamp.nanosec);
  return ns > 0 ? static_cast<uint64_t>(ns) : 0;
}

bool wait_for_termination_signal(double timeout_s) {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  const auto ns = static_cast<long long>(timeout_s > 0 ? timeout_s * 1e9 : 0);
  timespec ts{static_cast<time_t>(ns / 1000000000), static_cast<long>(ns % 1000000000)};
  return sigtimedwait(&set, nullptr, &ts) > 0;
}

uint64_t wall_ns() {
  return static_cast<uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
}

}  // namespace kestrel::bag
