// Glue between the stereo VO front end (components/stereo_odometry) and GraphSlam, shared by
// `kestrel slam run` and the graph_slam DDS component. Header-only: the graph_slam library
// itself does not depend on stereo_odometry.
#pragma once

#include "kestrel/graph_slam/graph_slam.h"
#include "kestrel/stereo_odometry/stereo_odometry.h"

namespace kestrel::graph_slam {

inline Keyframe to_slam_keyframe(const stereo_odometry::Keyframe& k, const Matrix6d& covariance,
                                 const stereo_odometry::OdometryResult& r) {
  Keyframe out;
  out.id = k.id;
  out.stamp = k.t;
  out.T_odom_base = k.T_odom_base;
  out.covariance = covariance;
  out.descriptors = k.descriptors;
  out.keypoints = k.keypoints;
  out.points_camera.reserve(k.points_camera.size());
  for (const auto& p : k.points_camera)
    out.points_camera.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  out.keypoint_ms = r.timings.detect_ms;
  out.descriptor_ms = r.timings.describe_ms;
  return out;
}

/// First-order accumulation of the VO's frame-to-frame covariance between keyframes.
class KeyframeCovariance {
 public:
  void add(const stereo_odometry::OdometryResult& r) { since_keyframe_ += r.delta_covariance; }
  /// The covariance since the previous keyframe (all zeros = GraphSlam's default sigmas); resets.
  Matrix6d take() {
    Matrix6d cov = since_keyframe_;
    if (!cov.allFinite() || !(cov.diagonal().array() > 0).all()) cov.setZero();
    since_keyframe_.setZero();
    return cov;
  }

 private:
  Matrix6d since_keyframe_ = Matrix6d::Zero();
};

}  // namespace kestrel::graph_slam
