#include "kestrel/rt/msgs.h"

namespace kestrel::rt {

std::vector<const dds_topic_descriptor_t*> all_descriptors() {
  return {
      &sensor_msgs_msg_dds__Image__desc,       &sensor_msgs_msg_dds__CameraInfo__desc,
      &sensor_msgs_msg_dds__PointCloud2__desc, &geometry_msgs_msg_dds__PoseStamped__desc,
      &geometry_msgs_msg_dds__PoseWithCovarianceStamped__desc,
      &geometry_msgs_msg_dds__TransformStamped__desc, &geometry_msgs_msg_dds__TwistStamped__desc,
      &nav_msgs_msg_dds__Odometry__desc,       &nav_msgs_msg_dds__Path__desc,
      &tf2_msgs_msg_dds__TFMessage__desc,      &octomap_msgs_msg_dds__Octomap__desc,
      &kestrel_msg_dds__StereoFrame__desc,     &kestrel_msg_dds__OctreeDelta__desc,
      &kestrel_msg_dds__OctreeSnapshot__desc,  &kestrel_msg_dds__PlannerStatus__desc,
      &kestrel_msg_dds__Graph__desc,           &kestrel_msg_dds__ComponentStats__desc,
      &kestrel_msg_dds__Ping__desc,
  };
}

const dds_topic_descriptor_t* find_descriptor(const std::string& type_name) {
  for (const auto* d : all_descriptors())
    if (type_name == d->m_typename) return d;
  return nullptr;
}

}  // namespace kestrel::rt
