// Every Kestrel topic type, with its TopicType<> registration. Include this (not the generated
// headers one by one) in components.
#pragma once

#include "builtin_interfaces/msg/Time.h"
#include "geometry_msgs/msg/Point.h"
#include "geometry_msgs/msg/Pose.h"
#include "geometry_msgs/msg/PoseStamped.h"
#include "geometry_msgs/msg/PoseWithCovarianceStamped.h"
#include "geometry_msgs/msg/TransformStamped.h"
#include "geometry_msgs/msg/TwistStamped.h"
#include "kestrel/msg/ComponentStats.h"
#include "kestrel/msg/Graph.h"
#include "kestrel/msg/OctreeDelta.h"
#include "kestrel/msg/OctreeSnapshot.h"
#include "kestrel/msg/Ping.h"
#include "kestrel/msg/PlannerStatus.h"
#include "kestrel/msg/StereoFrame.h"
#include "kestrel/rt/message.h"
#include "nav_msgs/msg/Odometry.h"
#include "nav_msgs/msg/Path.h"
#include "octomap_msgs/msg/Octomap.h"
#include "sensor_msgs/msg/CameraInfo.h"
#include "sensor_msgs/msg/Image.h"
#include "sensor_msgs/msg/PointCloud2.h"
#include "std_msgs/msg/Header.h"
#include "tf2_msgs/msg/TFMessage.h"

#include <string>
#include <vector>

namespace kestrel::rt {
KESTREL_TOPIC_TYPE(sensor_msgs_msg_dds__Image_);
KESTREL_TOPIC_TYPE(sensor_msgs_msg_dds__CameraInfo_);
KESTREL_TOPIC_TYPE(sensor_msgs_msg_dds__PointCloud2_);
KESTREL_TOPIC_TYPE(geometry_msgs_msg_dds__PoseStamped_);
KESTREL_TOPIC_TYPE(geometry_msgs_msg_dds__PoseWithCovarianceStamped_);
KESTREL_TOPIC_TYPE(geometry_msgs_msg_dds__TransformStamped_);
KESTREL_TOPIC_TYPE(geometry_msgs_msg_dds__TwistStamped_);
KESTREL_TOPIC_TYPE(nav_msgs_msg_dds__Odometry_);
KESTREL_TOPIC_TYPE(nav_msgs_msg_dds__Path_);
KESTREL_TOPIC_TYPE(tf2_msgs_msg_dds__TFMessage_);
KESTREL_TOPIC_TYPE(octomap_msgs_msg_dds__Octomap_);
KESTREL_TOPIC_TYPE(kestrel_msg_dds__StereoFrame_);
KESTREL_TOPIC_TYPE(kestrel_msg_dds__OctreeDelta_);
KESTREL_TOPIC_TYPE(kestrel_msg_dds__OctreeSnapshot_);
KESTREL_TOPIC_TYPE(kestrel_msg_dds__PlannerStatus_);
KESTREL_TOPIC_TYPE(kestrel_msg_dds__Graph_);
KESTREL_TOPIC_TYPE(kestrel_msg_dds__ComponentStats_);
KESTREL_TOPIC_TYPE(kestrel_msg_dds__Ping_);

/// Descriptor of a type by its DDS type name ("sensor_msgs::msg::dds_::Image_"), for the CLI
/// tools that only know a topic's advertised type; nullptr when unknown.
const dds_topic_descriptor_t* find_descriptor(const std::string& type_name);
/// All known descriptors.
std::vector<const dds_topic_descriptor_t*> all_descriptors();
}  // namespace kestrel::rt
