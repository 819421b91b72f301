// stereo_odometry: the DDS adapter of the stereo VO library. /stereo/frame (StereoFrame_) ->
// [Rectifier, for raw frames] -> StereoOdometry::process -> /odom (nav_msgs/Odometry) and /tf
// (odom -> base_link), both stamped with the input frame's stamp exactly, so downstream
// components (and a lockstep simulator waiting for an ack) match them by stamp.
// The VO is built from the frame's CameraInfos and rebuilt when they change; the pose carries
// over a rebuild. Bad frames are logged and dropped; a non-finite result is never published.
// With `state_path` the last pose is saved after every frame and a restart within the same
// `kestrel launch` run (KESTREL_RUN_ID) continues from it (resume_state.h).
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdlib>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/features/features.h"
#include "kestrel/rt/component.h"
#include "kestrel/rt/convert.h"
#include "kestrel/stereo_depth/rectifier.h"
#include "kestrel/stereo_odometry/resume_state.h"
#include "kestrel/stereo_odometry/stereo_odometry.h"

namespace kestrel::stereo_odometry {
namespace {

using Frame = kestrel_msg_dds__StereoFrame_;
using Odometry = nav_msgs_msg_dds__Odometry_;
using Tf = tf2_msgs_msg_dds__TFMessage_;

constexpr const char* kInput = "stereo/frame";
constexpr size_t kMaxDistinctLogged = 32;  // distinct drop reasons logged; later ones are only counted

// T_base_camera from 9 (rotation, row-major) or 16 (homogeneous, row-major) numbers.
Eigen::Isometry3d parse_T_base_camera(const Parameters& p, const Eigen::Isometry3d& fallback) {
  const std::vector<double> v = p.get_doubles("T_base_camera", {});
  if (v.empty()) return fallback;
  if (v.size() != 9 && v.size() != 16)
    p.fail("T_base_camera", "expected 9 (rotation) or 16 (4x4 homogeneous) row-major numbers, got " +
                                std::to_string(v.size()));
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const int cols = v.size() == 9 ? 3 : 4;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = v[r * cols + c];
  if (cols == 4) {
    T.translation() = Eigen::Vector3d(v[3], v[7], v[11]);
    if (std::abs(v[12]) > 1e-9 || std::abs(v[13]) > 1e-9 || std::abs(v[14]) > 1e-9 || std::abs(v[15] - 1) > 1e-9)
      p.fail("T_base_camera", "the last row of a homogeneous transform must be 0 0 0 1");
  }
  if (!T.matrix().allFinite()) p.fail("T_base_camera", "contains NaN/inf");
  const Eigen::Matrix3d R = T.linear();
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0)
    p.fail("T_base_camera", "the rotation part is not a proper rotation (orthonormal, det +1)");
  return T;
}

class StereoOdometryComponent : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    node_ = &node;
    const Parameters& p = node.params();
    StereoOdometryOptions& o = options_;
    o.features.method = p.get_choice("features", o.features.method, features::known_methods());
    o.features.max_features = static_cast<int>(p.get_int("max_features", o.features.max_features, 10, 100000));
    o.min_inliers = static_cast<int>(p.get_int("min_inliers", o.min_inliers, 3, 10000));
    o.max_speed_mps = p.get_double("max_speed_mps", o.max_speed_mps, 0.01, 1000.0);
    o.recovery_max_gap_s = p.get_double("recovery_max_gap_s", o.recovery_max_gap_s, 0.0, 10.0);
    o.min_depth_m = p.get_double("min_depth_m", o.min_depth_m, 0.01, 1000.0);
    o.max_depth_m = p.get_double("max_depth_m", o.max_depth_m, 0.02, 10000.0);
    if (o.max_depth_m <= o.min_depth_m) p.fail("max_depth_m", "must be larger than min_depth_m");
    o.keyframe_translation_m = p.get_double("keyframe_translation_m", o.keyframe_translation_m, 1e-3, 1000.0);
    o.keyframe_rotation_rad =
        p.get_double("keyframe_rotation_deg", o.keyframe_rotation_rad * 180.0 / M_PI, 0.01, 180.0) * M_PI / 180.0;
    o.keyframe_min_overlap = p.get_double("keyframe_min_overlap", o.keyframe_min_overlap, 0.0, 1.0);
    o.T_base_camera = parse_T_base_camera(p, o.T_base_camera);
    const std::vector<double> pose = p.get_doubles("initial_pose", {0, 0, 0, 0}, 4);
    for (double x : pose)
      if (!std::isfinite(x)) p.fail("initial_pose", "contains NaN/inf");
    o.initial_pose = Eigen::Translation3d(pose[0], pose[1], pose[2]) *
                     Eigen::AngleAxisd(pose[3], Eigen::Vector3d::UnitZ());
    odom_frame_ = p.get_string("odom_frame", "odom");
    base_frame_ = p.get_string("base_frame", "base_link");
    if (odom_frame_.empty() || base_frame_.empty() || odom_frame_ == base_frame_)
      p.fail("base_frame", "odom_frame and base_frame must be non-empty and differ");
    publish_tf_ = p.get_bool("publish_tf", true);
    state_path_ = p.get_string("state_path", "");
    if (const char* run = std::getenv("KESTREL_RUN_ID")) run_id_ = run;
    if (!state_path_.empty()) resume_from_saved_state(node.name());
    const rt::Qos qos = rt::Qos::by_name(p.get_choice("qos", "sensor", {"sensor", "state", "keep_all"}));
    try {
      o.validate();
      features::FeatureExtractor probe(o.features);  // rejects option combinations now, not per frame
    } catch (const std::invalid_argument& e) {
      p.fail("features", e.what());
    }

    odom_pub_ = node.create_publisher<Odometry>("odom", rt::Qos::state());
    if (publish_tf_) tf_pub_ = node.create_publisher<Tf>("tf", rt::Qos::state());
    sub_ = node.create_subscription<Frame>(kInput, qos, [this](const rt::MessagePtr<Frame>& f) { on_frame(*f); });
    KLOG_INFO(node.name(), "features " << o.features.method << " max " << o.features.max_features << ", min inliers "
                                       << o.min_inliers << ", input qos " << qos.describe() << ", " << odom_frame_
                                       << " -> " << base_frame_);
    node.set_status("waiting for frames");
  }

 private:
  void on_frame(const Frame& f) {
    rt::ScopedTimer total(node_->timing("total"));
    try {
      const cv::Mat left_raw = rt::camera_image(f.left, kInput, "left");
      const cv::Mat right_raw = rt::camera_image(f.right, kInput, "right");
      const int64_t stamp_ns = rt::to_ns(f.header.stamp);
      ensure_odometry(f);
      cv::Mat left, right;
      {
        rt::ScopedTimer t(node_->timing("rectify"));  // ~0 for rectified input (no copy)
        rectifier_->rectify(left_raw, right_raw, &left, &right);
      }
      const OdometryResult r = vo_->process(static_cast<double>(stamp_ns) * 1e-9, left, right);
      node_->timing("detect").record(r.timings.detect_ms);
      node_->timing("describe").record(r.timings.describe_ms);
      node_->timing("match").record(r.timings.match_ms);
      node_->timing("estimate").record(r.timings.estimate_ms);
      if (!r.T_odom_base.matrix().allFinite() || !r.twist.allFinite() || !r.pose_covariance.allFinite() ||
          !r.twist_covariance.allFinite()) {
        // The library is supposed to hold the pose instead; never hand NaN downstream.
        ++non_finite_;
        vo_.reset();  // rebuilt from the next frame, from the last published pose
        throw InputError(kInput, "result", "visual odometry produced a non-finite estimate; VO restarted");
      }
      publish(f, r);
      last_pose_ = r.T_odom_base;
      save_state(stamp_ns);
      ++processed_;
      switch (r.status) {
        case TrackingStatus::kOk: ++ok_; break;
        case TrackingStatus::kReset: ++resets_; break;
        case TrackingStatus::kLost: ++lost_; break;
      }
      keyframes_ += r.is_keyframe ? 1 : 0;
      std::string state = to_string(r.status);
      if (!r.status_reason.empty()) state += " (" + r.status_reason + ")";
      if (r.status != TrackingStatus::kOk && r.status_reason != last_reason_)
        KLOG_WARN(node_->name(), "frame " << f.sequence_number << ": " << state);
      last_reason_ = r.status_reason;
      node_->set_status(state + ", inliers " + std::to_string(r.inliers) + " | " + counters());
    } catch (const InputError& e) {
      drop(f, e.what());
    } catch (const std::invalid_argument& e) {
      drop(f, e.what());
    }
  }

  // A restarted VO process (same run) continues from the pose its predecessor saved; the first
  // frame after the restart then holds that pose, as the first frame of any run holds its
  // initial pose. A state of another run, or of a single-process launch, is left alone.
  void resume_from_saved_state(const std::string& name) {
    const std::optional<ResumeState> saved = load_resume_state(state_path_);  // damage -> InputError
    if (!saved) return;
    if (run_id_.empty() || saved->run_id != run_id_) {
      KLOG_INFO(name, "VO state " << state_path_ << " is from another run (" << saved->run_id
                                  << "): starting from initial_pose");
      return;
    }
    options_.initial_pose = saved->T_odom_base;
    const Eigen::Vector3d t = saved->T_odom_base.translation();
    KLOG_INFO(name, "restarted: continuing from the saved pose (" << t.x() << ", " << t.y() << ", " << t.z()
                                                                  << ") of frame stamp " << saved->stamp_ns << " ns, "
                                                                  << state_path_);
  }

  void save_state(int64_t stamp_ns) {
    if (state_path_.empty()) return;
    try {
      save_resume_state(state_path_, {run_id_, stamp_ns, last_pose_});
    } catch (const InputError& e) {
      // The pose is already published; a state that cannot be saved only weakens a restart.
      if (!state_warned_) KLOG_WARN(node_->name(), e.what());
      state_warned_ = true;
    }
  }

  // Builds (or rebuilds on a calibration change) the rectifier and the VO. Throws before
  // replacing anything, so a bad calibration leaves the previous VO intact.
  void ensure_odometry(const Frame& f) {
    std::vector<double> signature = rt::camera_signature(f);
    if (vo_ && signature == signature_) return;
    const StereoCalibration calib = rt::calibration_from_frame(f, kInput);
    auto rectifier = std::make_unique<stereo::Rectifier>(calib);
    StereoOdometryOptions options = options_;
    if (built_) options.initial_pose = last_pose_;  // continue where the previous VO stopped
    auto vo = std::make_unique<StereoOdometry>(rectifier->rectified_calibration(), options);
    const StereoCalibration& r = rectifier->rectified_calibration();
    KLOG_INFO(node_->name(), (built_ ? "camera infos changed, VO rebuilt (pose kept): " : "VO built from camera infos: ")
                                 << r.width << "x" << r.height << " fx " << r.fx << " cx " << r.cx << " cy " << r.cy
                                 << " baseline " << r.baseline_m << " m, "
                                 << (rectifier->is_identity() ? "rectified input" : "raw input, rectifying"));
    rectifier_ = std::move(rectifier);
    vo_ = std::move(vo);
    signature_ = std::move(signature);
    if (built_) ++rebuilds_;
    built_ = true;
  }

  void publish(const Frame& f, const OdometryResult& r) {
    auto odom = rt::make_message<Odometry>();
    rt::fill_header(odom->header, 0, odom_frame_);
    odom->header.stamp = f.header.stamp;  // exactly the frame's stamp (matched downstream)
    rt::set_string(odom->child_frame_id, base_frame_);
    rt::fill_pose(odom->pose.pose, r.T_odom_base);
    odom->twist.twist.linear.x = r.twist[0];
    odom->twist.twist.linear.y = r.twist[1];
    odom->twist.twist.linear.z = r.twist[2];
    odom->twist.twist.angular.x = r.twist[3];
    odom->twist.twist.angular.y = r.twist[4];
    odom->twist.twist.angular.z = r.twist[5];
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) {  // row-major, REP-103 order (x, y, z, rotX, rotY, rotZ)
        odom->pose.covariance[i * 6 + j] = r.pose_covariance(i, j);
        odom->twist.covariance[i * 6 + j] = r.twist_covariance(i, j);
      }
    if (tf_pub_) {
      auto tf = rt::make_message<Tf>();
      rt::resize_sequence(tf->transforms, 1);
      geometry_msgs_msg_dds__TransformStamped_& t = tf->transforms._buffer[0];
      rt::fill_header(t.header, 0, odom_frame_);
      t.header.stamp = f.header.stamp;
      rt::set_string(t.child_frame_id, base_frame_);
      rt::fill_transform(t.transform, r.T_odom_base);
      tf_pub_->publish(tf);
    }
    odom_pub_->publish(odom);  // last: it is also the lockstep ack
  }

  std::string counters() const {
    return "frames " + std::to_string(processed_) + ", ok " + std::to_string(ok_) + ", reset " +
           std::to_string(resets_) + ", lost " + std::to_string(lost_) + ", dropped " + std::to_string(dropped_) +
           ", keyframes " + std::to_string(keyframes_) + ", rebuilds " + std::to_string(rebuilds_);
  }

  void drop(const Frame& f, const std::string& error) {
    ++dropped_;
    node_->set_status("dropped frame " + std::to_string(f.sequence_number) + ": " + error + " | " + counters());
    if (logged_.size() < kMaxDistinctLogged && logged_.insert(error).second)
      KLOG_WARN(node_->name(), "dropped frame " << f.sequence_number << " (repeats not logged): " << error);
  }

  rt::Node* node_ = nullptr;
  StereoOdometryOptions options_;
  std::string odom_frame_, base_frame_;
  bool publish_tf_ = true;
  std::unique_ptr<stereo::Rectifier> rectifier_;
  std::unique_ptr<StereoOdometry> vo_;
  std::vector<double> signature_;
  bool built_ = false;
  std::string state_path_, run_id_;
  bool state_warned_ = false;
  Eigen::Isometry3d last_pose_ = Eigen::Isometry3d::Identity();
  std::string last_reason_;
  std::set<std::string> logged_;
  uint64_t processed_ = 0, ok_ = 0, resets_ = 0, lost_ = 0, dropped_ = 0, keyframes_ = 0, rebuilds_ = 0;
  uint64_t non_finite_ = 0;
  std::shared_ptr<rt::Publisher<Odometry>> odom_pub_;
  std::shared_ptr<rt::Publisher<Tf>> tf_pub_;
  std::shared_ptr<rt::Subscription<Frame>> sub_;
};

}  // namespace
}  // namespace kestrel::stereo_odometry

KESTREL_REGISTER_COMPONENT(kestrel::stereo_odometry::StereoOdometryComponent, "stereo_odometry",
                           "stereo visual odometry: /stereo/frame -> /odom + /tf (odom -> base_link)");
