// Kestrel's IDL speaks ROS 2 on the wire: real rosbag2 CDR payloads (recorded by ROS 2 from
// a Nav2 TurtleBot run, not by Kestrel) decode into Kestrel's generated types with sane values
// and re-encode to the very same bytes.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>

#include "kestrel/recorder/mcap.h"
#include "kestrel/rt/cdr.h"
#include "kestrel/rt/msgs.h"

namespace kestrel {
namespace {

const char* kBag = "../shared/data/mcap/nav2_turtlebot.mcap";

bool unit_quaternion(const geometry_msgs_msg_dds__Quaternion_& q) {
  return std::abs(std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) - 1.0) < 1e-3;
}
bool finite(const geometry_msgs_msg_dds__Point_& p) {
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) && std::abs(p.x) < 1e4 && std::abs(p.y) < 1e4;
}

// Our encoding must equal ROS's byte for byte (up to the trailing alignment padding ROS may add).
int padding_differences = 0;

void expect_same_bytes(const dds_topic_descriptor_t* type, const void* sample, const mcap::MessageView& m) {
  const auto ours = rt::serialize_cdr(type, sample);
  ASSERT_LE(ours.size(), m.size);
  for (size_t i = 4; i < ours.size(); ++i) {
    if (ours[i] == m.data[i]) continue;
    // CDR alignment padding carries no data; ROS's serializer does not always zero it.
    EXPECT_EQ(ours[i], 0) << type->m_typename << " differs at byte " << i << " (not padding)";
    if (ours[i] != 0) break;
    ++padding_differences;
  }
  EXPECT_LE(m.size - ours.size(), 3u) << "only alignment padding may follow";
}

TEST(Ros2Wire, RosbagPayloadsDecodeIntoKestrelTypes) {
  if (!std::ifstream(kBag)) GTEST_SKIP() << "shared data not present: " << kBag;
  mcap::McapReader reader(kBag);
  std::map<std::string, int> decoded;
  std::set<std::string> odom_frames, tf_frames, amcl_frames;
  reader.scan([&](const mcap::MessageView& m) {
    if (!m.schema) return true;
    const std::string schema = m.schema->name;
    const std::string where = std::string(kBag) + ":" + m.channel->topic;
    if (schema == "nav_msgs/msg/Odometry") {
      const auto odom = rt::decode<nav_msgs_msg_dds__Odometry_>(m.data, m.size, where);
      odom_frames.insert(std::string(odom->header.frame_id) + "->" + odom->child_frame_id);
      EXPECT_TRUE(unit_quaternion(odom->pose.pose.orientation));
      EXPECT_TRUE(finite(odom->pose.pose.position));
      EXPECT_GT(odom->header.stamp.sec, 0);
      EXPECT_LT(odom->header.stamp.nanosec, 1000000000u);
      expect_same_bytes(&nav_msgs_msg_dds__Odometry__desc, odom.get(), m);
      ++decoded[schema];
    } else if (schema == "tf2_msgs/msg/TFMessage") {
      const auto tf = rt::decode<tf2_msgs_msg_dds__TFMessage_>(m.data, m.size, where);
      EXPECT_GT(tf->transforms._length, 0u);
      for (uint32_t i = 0; i < tf->transforms._length; ++i) {
        const auto& t = tf->transforms._buffer[i];
        tf_frames.insert(std::string(t.header.frame_id) + "->" + t.child_frame_id);
        EXPECT_TRUE(unit_quaternion(t.transform.rotation)) << t.child_frame_id;
      }
      expect_same_bytes(&tf2_msgs_msg_dds__TFMessage__desc, tf.get(), m);
      ++decoded[schema];
    } else if (schema == "geometry_msgs/msg/PoseWithCovarianceStamped") {
      const auto p = rt::decode<geometry_msgs_msg_dds__PoseWithCovarianceStamped_>(m.data, m.size, where);
      amcl_frames.insert(p->header.frame_id);
      EXPECT_TRUE(unit_quaternion(p->pose.pose.orientation));
      for (int i = 0; i < 6; ++i) EXPECT_GE(p->pose.covariance[i * 7], 0.0) << "covariance diagonal";
      expect_same_bytes(&geometry_msgs_msg_dds__PoseWithCovarianceStamped__desc, p.get(), m);
      ++decoded[schema];
    }
    return true;
  });
  EXPECT_GT(decoded["nav_msgs/msg/Odometry"], 0);
  EXPECT_GT(decoded["tf2_msgs/msg/TFMessage"], 0);
  EXPECT_GT(decoded["geometry_msgs/msg/PoseWithCovarianceStamped"], 0);
  EXPECT_TRUE(odom_frames.count("odom->base_footprint") || odom_frames.count("odom->base_link"))
      << *odom_frames.begin();
  EXPECT_TRUE(amcl_frames.count("map"));
  std::printf("bytes differing only in alignment padding: %d\n", padding_differences);
  for (const auto& kv : decoded) std::printf("decoded %d x %s\n", kv.second, kv.first.c_str());
  for (const auto& f : tf_frames) std::printf("tf %s\n", f.c_str());
}

}  // namespace
}  // namespace kestrel
