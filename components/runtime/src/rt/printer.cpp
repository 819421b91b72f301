#include "kestrel/rt/printer.h"

#include <cstring>
#include <iomanip>
#include <sstream>

#include "kestrel/rt/msgs.h"

namespace kestrel::rt {
namespace {

class Out {
 public:
  Out& key(const std::string& k) {
    os_ << std::string(indent_ * 2, ' ') << k << ":";
    return *this;
  }
  template <class V>
  void value(const V& v) {
    os_ << ' ' << v << '\n';
  }
  void str(const char* s) { os_ << " \"" << (s ? s : "") << "\"\n"; }
  void open() {
    os_ << '\n';
    ++indent_;
  }
  void close() { --indent_; }
  template <class V>
  void array(const V* v, size_t n) {
    os_ << " [";
    for (size_t i = 0; i < n; ++i) os_ << (i ? ", " : "") << v[i];
    os_ << "]\n";
  }
  std::string text() const { return os_.str(); }
  std::ostringstream& raw() { return os_; }

 private:
  std::ostringstream os_;
  int indent_ = 0;
};

void print(Out& o, const builtin_interfaces_msg_dds__Time_& t) {
  o.open();
  o.key("sec").value(t.sec);
  o.key("nanosec").value(t.nanosec);
  o.close();
}
void print(Out& o, const std_msgs_msg_dds__Header_& h) {
  o.open();
  o.key("stamp");
  print(o, h.stamp);
  o.key("frame_id").str(h.frame_id);
  o.close();
}
void print_xyz(Out& o, double x, double y, double z) {
  o.open();
  o.key("x").value(x);
  o.key("y").value(y);
  o.key("z").value(z);
  o.close();
}
void print(Out& o, const geometry_msgs_msg_dds__Pose_& p) {
  o.open();
  o.key("position");
  print_xyz(o, p.position.x, p.position.y, p.position.z);
  o.key("orientation");
  o.open();
  o.key("x").value(p.orientation.x);
  o.key("y").value(p.orientation.y);
  o.key("z").value(p.orientation.z);
  o.key("w").value(p.orientation.w);
  o.close();
  o.close();
}
void print(Out& o, const geometry_msgs_msg_dds__Transform_& t) {
  o.open();
  o.key("translation");
  print_xyz(o, t.translation.x, t.translation.y, t.translation.z);
  o.key("rotation");
  o.open();
  o.key("x").value(t.rotation.x);
  o.key("y").value(t.rotation.y);
  o.key("z").value(t.rotation.z);
  o.key("w").value(t.rotation.w);
  o.close();
  o.close();
}
void print(Out& o, const sensor_msgs_msg_dds__Image_& m) {
  o.open();
  o.key("header");
  print(o, m.header);
  o.key("height").value(m.height);
  o.key("width").value(m.width);
  o.key("encoding").str(m.encoding);
  o.key("is_bigendian").value(static_cast<int>(m.is_bigendian));
  o.key("step").value(m.step);
  o.key("data").value("<" + std::to_string(m.data._length) + " bytes>");
  o.close();
}
void print(Out& o, const sensor_msgs_msg_dds__CameraInfo_& m) {
  o.open();
  o.key("header");
  print(o, m.header);
  o.key("height").value(m.height);
  o.key("width").value(m.width);
  o.key("distortion_model").str(m.distortion_model);
  o.key("d").array(m.d._buffer, m.d._length);
  o.key("k").array(m.k, 9);
  o.key("r").array(m.r, 9);
  o.key("p").array(m.p, 12);
  o.close();
}

void print_sample(Out& o, const dds_topic_descriptor_t* type, const void* s) {
  const std::string name = type->m_typename;
  if (type == &sensor_msgs_msg_dds__Image__desc) {
    const auto& m = *static_cast<const sensor_msgs_msg_dds__Image_*>(s);
    o.key("image");
    print(o, m);
  } else if (type == &sensor_msgs_msg_dds__CameraInfo__desc) {
    o.key("camera_info");
    print(o, *static_cast<const sensor_msgs_msg_dds__CameraInfo_*>(s));
  } else if (type == &sensor_msgs_msg_dds__PointCloud2__desc) {
    const auto& m = *static_cast<const sensor_msgs_msg_dds__PointCloud2_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("height").value(m.height);
    o.key("width").value(m.width);
    o.key("fields").raw() << " [";
    for (uint32_t i = 0; i < m.fields._length; ++i)
      o.raw() << (i ? ", " : "") << (m.fields._buffer[i].name ? m.fields._buffer[i].name : "");
    o.raw() << "]\n";
    o.key("point_step").value(m.point_step);
    o.key("data").value("<" + std::to_string(m.data._length) + " bytes>");
    o.key("is_dense").value(m.is_dense ? "true" : "false");
  } else if (type == &geometry_msgs_msg_dds__PoseStamped__desc) {
    const auto& m = *static_cast<const geometry_msgs_msg_dds__PoseStamped_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("pose");
    print(o, m.pose);
  } else if (type == &geometry_msgs_msg_dds__PoseWithCovarianceStamped__desc) {
    const auto& m = *static_cast<const geometry_msgs_msg_dds__PoseWithCovarianceStamped_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("pose");
    print(o, m.pose.pose);
    o.key("covariance").array(m.pose.covariance, 36);
  } else if (type == &geometry_msgs_msg_dds__TransformStamped__desc) {
    const auto& m = *static_cast<const geometry_msgs_msg_dds__TransformStamped_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("child_frame_id").str(m.child_frame_id);
    o.key("transform");
    print(o, m.transform);
  } else if (type == &geometry_msgs_msg_dds__TwistStamped__desc) {
    const auto& m = *static_cast<const geometry_msgs_msg_dds__TwistStamped_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("linear");
    print_xyz(o, m.twist.linear.x, m.twist.linear.y, m.twist.linear.z);
    o.key("angular");
    print_xyz(o, m.twist.angular.x, m.twist.angular.y, m.twist.angular.z);
  } else if (type == &nav_msgs_msg_dds__Odometry__desc) {
    const auto& m = *static_cast<const nav_msgs_msg_dds__Odometry_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("child_frame_id").str(m.child_frame_id);
    o.key("pose");
    print(o, m.pose.pose);
    o.key("pose_covariance_diagonal").raw() << " [" << m.pose.covariance[0] << ", " << m.pose.covariance[7] << ", "
                                            << m.pose.covariance[14] << ", " << m.pose.covariance[21] << ", "
                                            << m.pose.covariance[28] << ", " << m.pose.covariance[35] << "]\n";
    o.key("linear");
    print_xyz(o, m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z);
    o.key("angular");
    print_xyz(o, m.twist.twist.angular.x, m.twist.twist.angular.y, m.twist.twist.angular.z);
  } else if (type == &nav_msgs_msg_dds__Path__desc) {
    const auto& m = *static_cast<const nav_msgs_msg_dds__Path_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("poses").value(std::to_string(m.poses._length) + " waypoints");
    for (uint32_t i = 0; i < m.poses._length; ++i) {
      const auto& p = m.poses._buffer[i].pose.position;
      std::ostringstream xyz;
      xyz << std::fixed << std::setprecision(3) << "[" << p.x << ", " << p.y << ", " << p.z << "]";
      o.key("  - ").value(xyz.str());
    }
  } else if (type == &tf2_msgs_msg_dds__TFMessage__desc) {
    const auto& m = *static_cast<const tf2_msgs_msg_dds__TFMessage_*>(s);
    o.key("transforms").value(std::to_string(m.transforms._length));
    for (uint32_t i = 0; i < m.transforms._length; ++i) {
      const auto& t = m.transforms._buffer[i];
      o.key("- header");
      print(o, t.header);
      o.key("  child_frame_id").str(t.child_frame_id);
      o.key("  transform");
      print(o, t.transform);
    }
  } else if (type == &octomap_msgs_msg_dds__Octomap__desc) {
    const auto& m = *static_cast<const octomap_msgs_msg_dds__Octomap_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("binary").value(m.binary ? "true" : "false");
    o.key("id").str(m.id);
    o.key("resolution").value(m.resolution);
    o.key("data").value("<" + std::to_string(m.data._length) + " bytes>");
  } else if (type == &kestrel_msg_dds__StereoFrame__desc) {
    const auto& m = *static_cast<const kestrel_msg_dds__StereoFrame_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("sequence_number").value(m.sequence_number);
    o.key("rectified").value(m.rectified ? "true" : "false");
    o.key("baseline").value(m.baseline);
    o.key("left");
    print(o, m.left);
    o.key("right");
    print(o, m.right);
  } else if (type == &kestrel_msg_dds__OctreeDelta__desc) {
    const auto& m = *static_cast<const kestrel_msg_dds__OctreeDelta_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("sequence_number").value(m.sequence_number);
    o.key("session").value(m.session);
    o.key("resolution").value(m.resolution);
    o.key("leaves").value(m.leaves._length);
  } else if (type == &kestrel_msg_dds__OctreeSnapshot__desc) {
    const auto& m = *static_cast<const kestrel_msg_dds__OctreeSnapshot_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("sequence_number").value(m.sequence_number);
    o.key("session").value(m.session);
    o.key("resolution").value(m.octomap.resolution);
    o.key("data").value("<" + std::to_string(m.octomap.data._length) + " bytes>");
  } else if (type == &kestrel_msg_dds__PlannerStatus__desc) {
    const auto& m = *static_cast<const kestrel_msg_dds__PlannerStatus_*>(s);
    static const char* names[] = {"NO_GOAL", "PLANNING", "PATH_VALID", "GOAL_UNREACHABLE", "GOAL_IN_OBSTACLE",
                                  "START_IN_OBSTACLE", "INPUTS_STALE", "GOAL_REACHED"};
    o.key("header");
    print(o, m.header);
    o.key("status").value(m.status < 8 ? names[m.status] : "UNKNOWN");
    o.key("detail").str(m.detail);
    o.key("goal");
    print_xyz(o, m.goal.x, m.goal.y, m.goal.z);
    o.key("cost").value(m.cost);
    o.key("length_m").value(m.length_m);
    o.key("plan_ms").value(m.plan_ms);
    o.key("expansions").value(m.expansions);
    o.key("map_sequence").value(m.map_sequence);
    o.key("replans").value(m.replans);
  } else if (type == &kestrel_msg_dds__Graph__desc) {
    const auto& m = *static_cast<const kestrel_msg_dds__Graph_*>(s);
    o.key("header");
    print(o, m.header);
    o.key("nodes").value(m.nodes._length);
    o.key("edges").value(m.edges._length);
    o.key("loops_accepted").value(m.loops_accepted);
    o.key("loops_rejected").value(m.loops_rejected);
  } else if (type == &kestrel_msg_dds__ComponentStats__desc) {
    const auto& m = *static_cast<const kestrel_msg_dds__ComponentStats_*>(s);
    o.key("component").str(m.component);
    o.key("type").str(m.type);
    o.key("process").str(m.process);
    o.key("pid").value(m.pid);
    o.key("state").value(static_cast<int>(m.state));
    o.key("status").str(m.status);
    o.key("heartbeat").value(m.heartbeat);
    o.key("cpu_percent").value(m.cpu_percent);
    o.key("rss_bytes").value(m.rss_bytes);
    for (uint32_t i = 0; i < m.timings._length; ++i) {
      const auto& t = m.timings._buffer[i];
      std::ostringstream v;
      v << std::fixed << std::setprecision(3) << "count " << t.count << ", median " << t.median_ms << " ms, p95 "
        << t.p95_ms << " ms, max " << t.max_ms << " ms";
      o.key(std::string("timing.") + (t.name ? t.name : "")).value(v.str());
    }
  } else if (type == &kestrel_msg_dds__Ping__desc) {
    const auto& m = *static_cast<const kestrel_msg_dds__Ping_*>(s);
    o.key("sequence_number").value(m.sequence_number);
    o.key("send_time_ns").value(m.send_time_ns);
    o.key("payload").value("<" + std::to_string(m.payload._length) + " bytes>");
  }
}

}  // namespace

std::string format_message(const dds_topic_descriptor_t* type, const void* sample) {
  Out o;
  print_sample(o, type, sample);
  return o.text();
}

}  // namespace kestrel::rt
