// graph_slam: the DDS adapter of the graph SLAM library.
//
//   /stereo/frame (StereoFrame_) -> [Rectifier, raw frames] -> own StereoOdometry front end
//     -> on VO keyframes: GraphSlam::process -> /slam/graph (Graph_, after each keyframe)
//   every good frame: /tf map -> odom (REP-105) and /slam/pose (T_map_base = T_map_odom * T_odom_base)
//
// Why its own front end instead of subscribing /odom: a SLAM keyframe needs descriptors,
// keypoints and their 3D points, which no existing topic carries, and recomputing features on
// keyframes selected from /odom would need the stereo images of the same stamp anyway. With the
// same VO options and the same frames, the VO inside this component is deterministic and gives
// the same T_odom_base as a separate stereo_odometry component, so map -> odom composes with the
// published odom -> base_link.
//
// The GraphSlam (and the map given by `map_path`) is built on the first frame, from its
// CameraInfos: the intrinsics come from the data, and configure() must not block. A calibration
// change afterwards rebuilds the VO (pose kept); the SLAM keeps the first intrinsics (warned).
// Bad frames are logged (distinct reasons only) and dropped, never crash the process.
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <fstream>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "../vo_keyframe.h"
#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/graph_slam/graph_slam.h"
#include "kestrel/rt/clock.h"
#include "kestrel/rt/component.h"
#include "kestrel/rt/convert.h"
#include "kestrel/stereo_depth/rectifier.h"
#include "kestrel/stereo_odometry/stereo_odometry.h"

namespace kestrel::graph_slam {
namespace {

using Frame = kestrel_msg_dds__StereoFrame_;
using Tf = tf2_msgs_msg_dds__TFMessage_;
using PoseStamped = geometry_msgs_msg_dds__PoseStamped_;
using Graph = kestrel_msg_dds__Graph_;

constexpr const char* kInput = "stereo/frame";
constexpr size_t kMaxDistinctLogged = 32;  // distinct drop reasons logged; later ones are only counted

void fill_information(double (&out)[36], const Matrix6d& m) {
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) out[i * 6 + j] = m(i, j);
}

class GraphSlamComponent : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    node_ = &node;
    const Parameters& p = node.params();
    // Front end (the VO keyframe policy decides which frames become SLAM nodes).
    stereo_odometry::StereoOdometryOptions& vo = vo_options_;
    vo.features.max_features = static_cast<int>(p.get_int("max_features", vo.features.max_features, 10, 100000));
    vo.keyframe_translation_m = p.get_double("keyframe_translation_m", vo.keyframe_translation_m, 1e-3, 1000.0);
    vo.keyframe_rotation_rad =
        p.get_double("keyframe_rotation_deg", vo.keyframe_rotation_rad * 180.0 / M_PI, 0.01, 180.0) * M_PI / 180.0;
    try {
      vo.validate();
    } catch (const std::invalid_argument& e) {
      p.fail("max_features", e.what());
    }
    // Back end.
    GraphSlamOptions& o = slam_options_;
    o.filter.accept_threshold = p.get_double("loop_threshold", o.filter.accept_threshold, 1e-3, 1.0);
    o.filter.recent_excluded = static_cast<int>(p.get_int("recent_excluded", o.filter.recent_excluded, 0, 100000));
    o.verifier.min_inliers = static_cast<int>(p.get_int("min_inliers", o.verifier.min_inliers, 6, 10000));
    o.verifier.reprojection_px = p.get_double("reprojection_px", o.verifier.reprojection_px, 0.1, 100.0);
    o.verifier.max_depth_m = p.get_double("max_depth_m", o.verifier.max_depth_m, 0.1, 10000.0);
    o.min_features_lo = static_cast<int>(p.get_int("min_features_lo", o.min_features_lo, 1, 100000));
    o.min_features_hi = static_cast<int>(p.get_int("min_features_hi", o.min_features_hi, 1, 100000));
    if (o.min_features_hi < o.min_features_lo) p.fail("min_features_hi", "must be >= min_features_lo");
    o.odom_sigma_translation = p.get_double("odom_sigma_translation", o.odom_sigma_translation, 1e-6, 100.0);
    o.odom_sigma_rotation = p.get_double("odom_sigma_rotation", o.odom_sigma_rotation, 1e-6, 10.0);
    o.optimize_on_loop = p.get_bool("optimize_on_loop", o.optimize_on_loop);
    o.max_node_features = static_cast<size_t>(
        p.get_int("max_node_features", static_cast<long>(o.max_node_features), 0, 100000));
    o.consistency.enabled = p.get_bool("loop_consistency", o.consistency.enabled);
    o.consistency.chi2_threshold =
        p.get_double("loop_consistency_chi2", o.consistency.chi2_threshold, 0.1, 1e6);
    o.consistency.drift_translation_per_m =
        p.get_double("drift_translation_per_m", o.consistency.drift_translation_per_m, 0.0, 1.0);
    o.consistency.drift_rotation_per_m =
        p.get_double("drift_rotation_per_m", o.consistency.drift_rotation_per_m, 0.0, 1.0);
    o.T_base_camera = vo.T_base_camera;  // one camera mounting for both
    map_path_ = p.get_string("map_path", "");
    save_map_ = p.get_bool("save_map", !map_path_.empty());
    if (save_map_ && map_path_.empty()) p.fail("save_map", "needs map_path");
    autosave_keyframes_ = static_cast<int>(p.get_int("autosave_keyframes", 10, 0, 1000000));
    map_frame_ = p.get_string("map_frame", "map");
    odom_frame_ = p.get_string("odom_frame", "odom");
    base_frame_ = p.get_string("base_frame", "base_link");
    if (map_frame_.empty() || odom_frame_.empty() || base_frame_.empty() || map_frame_ == odom_frame_ ||
        odom_frame_ == base_frame_ || map_frame_ == base_frame_)
      p.fail("map_frame", "map_frame, odom_frame and base_frame must be non-empty and distinct");
    const rt::Qos qos = rt::Qos::by_name(p.get_choice("qos", "sensor", {"sensor", "state", "keep_all"}));

    tf_pub_ = node.create_publisher<Tf>("tf", rt::Qos::state());
    pose_pub_ = node.create_publisher<PoseStamped>("slam/pose", rt::Qos::state());
    graph_pub_ = node.create_publisher<Graph>("slam/graph", rt::Qos::map());  // late joiners get the latest
    sub_ = node.create_subscription<Frame>(kInput, qos, [this](const rt::MessagePtr<Frame>& f) { on_frame(*f); });
    KLOG_INFO(node.name(), "input qos " << qos.describe() << ", loop threshold " << o.filter.accept_threshold
                                        << ", min inliers " << o.verifier.min_inliers << ", map "
                                        << (map_path_.empty() ? "(none)" : map_path_)
                                        << (save_map_ ? " (saved on shutdown" : "")
                                        << (save_map_ && autosave_keyframes_ > 0
                                                ? " and every " + std::to_string(autosave_keyframes_) + " keyframes)"
                                                : save_map_ ? ")" : ""));
    node.set_status("waiting for frames");
  }

  void shutdown() override { save_map("shutdown"); }

 private:
  void on_frame(const Frame& f) {
    rt::ScopedTimer total(node_->timing("total"));
    try {
      const cv::Mat left_raw = rt::camera_image(f.left, kInput, "left");
      const cv::Mat right_raw = rt::camera_image(f.right, kInput, "right");
      ensure_pipeline(f);
      cv::Mat left, right;
      rectifier_->rectify(left_raw, right_raw, &left, &right);
      const double t = static_cast<double>(rt::to_ns(f.header.stamp)) * 1e-9;
      stereo_odometry::OdometryResult r;
      {
        rt::ScopedTimer vo_timer(node_->timing("vo"));
        r = vo_->process(t, left, right);
      }
      if (!r.T_odom_base.matrix().allFinite() || !r.delta_covariance.allFinite()) {
        vo_.reset();  // rebuilt from the next frame, from the last good pose
        throw InputError(kInput, "result", "visual odometry produced a non-finite estimate; VO restarted");
      }
      last_odom_ = r.T_odom_base;
      ++processed_;
      covariance_.add(r);
      if (r.is_keyframe && r.status == stereo_odometry::TrackingStatus::kOk) process_keyframe(f, r);
      publish_pose(f, r.T_odom_base);
      node_->set_status(std::string(stereo_odometry::to_string(r.status)) + " | " + counters());
    } catch (const InputError& e) {
      drop(f, e.what());
    } catch (const std::invalid_argument& e) {
      drop(f, e.what());
    }
  }

  void process_keyframe(const Frame& f, const stereo_odometry::OdometryResult& r) {
    const SlamOutput out = slam_->process(to_slam_keyframe(vo_->last_keyframe(), covariance_.take(), r));
    ++keyframes_;
    const NodeStatistics& s = out.stats;
    node_->timing("keypoint_detection").record(s.keypoint_ms);
    node_->timing("descriptor_extraction").record(s.descriptor_ms);
    node_->timing("signature_creation").record(s.signature_ms);
    node_->timing("loop_closure").record(s.loop_closure_ms);
    node_->timing("optimization").record(s.optimization_ms);
    node_->timing("slam_total").record(s.total_ms);
    if (out.loop) {
      const LoopClosureEvent& e = *out.loop;
      KLOG_INFO(node_->name(), "loop " << e.query_node << " -> " << e.candidate_node << " "
                                       << (e.accepted ? "accepted" : "rejected") << " (" << e.reason
                                       << ", posterior " << e.posterior << ", inliers " << e.inliers << ")");
    }
    localized_ = out.localized;
    if (out.localized) T_map_odom_ = out.T_map_odom;
    publish_graph(f);
    // Periodic save: a process that is killed (SIGKILL, power loss) never reaches shutdown().
    // save() writes a temporary file and renames it, so a kill mid-save leaves the last good map.
    if (autosave_keyframes_ > 0 && keyframes_ % autosave_keyframes_ == 0) save_map("autosave");
  }

  void save_map(const char* why) {
    if (!slam_ || !save_map_) return;
    if (map_load_failed_) {
      if (!warned_not_overwriting_)
        KLOG_WARN(node_->name(), "map " << map_path_ << " could not be loaded; not overwriting it");
      warned_not_overwriting_ = true;
      return;
    }
    try {
      slam_->save(map_path_);
      KLOG_INFO(node_->name(), "map saved (" << why << "): " << map_path_ << " (" << slam_->num_nodes()
                                             << " nodes, " << slam_->num_signatures() << " signatures)");
    } catch (const std::exception& e) {
      KLOG_ERROR(node_->name(), "saving the map to " << map_path_ << " failed: " << e.what());
    }
  }

  // Builds the rectifier, the VO and (once) the SLAM from the frame's CameraInfos. Throws
  // before replacing anything, so a bad calibration leaves the running pipeline intact.
  void ensure_pipeline(const Frame& f) {
    std::vector<double> signature = rt::camera_signature(f);
    if (vo_ && signature == signature_) return;
    auto rectifier = std::make_unique<stereo::Rectifier>(rt::calibration_from_frame(f, kInput));
    const StereoCalibration& calib = rectifier->rectified_calibration();
    stereo_odometry::StereoOdometryOptions vo_options = vo_options_;
    if (slam_) vo_options.initial_pose = last_odom_;  // odom continues across a rebuild
    auto vo = std::make_unique<stereo_odometry::StereoOdometry>(calib, vo_options);
    if (!slam_) {
      GraphSlamOptions o = slam_options_;
      o.camera = {calib.fx, calib.fy, calib.cx, calib.cy};
      slam_ = std::make_unique<GraphSlam>(make_slam(o));
      localized_ = slam_->localized();
      KLOG_INFO(node_->name(), "SLAM built from camera infos: " << calib.width << "x" << calib.height << " fx "
                                                                << calib.fx << " baseline " << calib.baseline_m
                                                                << " m");
    } else if (signature != signature_) {
      KLOG_WARN(node_->name(), "camera infos changed: VO rebuilt (odom pose kept); SLAM keeps its first intrinsics");
    }
    rectifier_ = std::move(rectifier);
    vo_ = std::move(vo);
    signature_ = std::move(signature);
  }

  GraphSlam make_slam(const GraphSlamOptions& o) {
    if (map_path_.empty() || !std::ifstream(map_path_).good()) {
      if (!map_path_.empty()) KLOG_INFO(node_->name(), "no map at " << map_path_ << ": starting a new one");
      return GraphSlam(o);
    }
    try {
      GraphSlam slam = GraphSlam::load(map_path_, o);
      KLOG_INFO(node_->name(), "map loaded: " << map_path_ << " (" << slam.num_nodes()
                                              << " nodes); not localized until a loop to it");
      return slam;
    } catch (const InputError& e) {
      map_load_failed_ = true;
      KLOG_ERROR(node_->name(), "cannot load map " << map_path_ << ": " << e.what() << "; starting a new map");
      return GraphSlam(o);
    }
  }

  void publish_pose(const Frame& f, const Eigen::Isometry3d& T_odom_base) {
    if (!localized_) return;  // map -> odom unknown until relocalised against the loaded map
    auto tf = rt::make_message<Tf>();
    rt::resize_sequence(tf->transforms, 1);
    geometry_msgs_msg_dds__TransformStamped_& t = tf->transforms._buffer[0];
    rt::fill_header(t.header, 0, map_frame_);
    t.header.stamp = f.header.stamp;
    rt::set_string(t.child_frame_id, odom_frame_);
    rt::fill_transform(t.transform, T_map_odom_);
    tf_pub_->publish(tf);
    auto pose = rt::make_message<PoseStamped>();
    rt::fill_header(pose->header, 0, map_frame_);
    pose->header.stamp = f.header.stamp;  // exactly the frame's stamp (matched downstream)
    rt::fill_pose(pose->pose, T_map_odom_ * T_odom_base);
    pose_pub_->publish(pose);
  }

  void publish_graph(const Frame& f) {
    const std::vector<Eigen::Isometry3d> poses = slam_->poses();
    const auto& edges = slam_->graph().edges();
    const auto& events = slam_->loop_events();
    auto g = rt::make_message<Graph>();
    rt::fill_header(g->header, 0, map_frame_);
    g->header.stamp = f.header.stamp;
    rt::resize_sequence(g->nodes, static_cast<uint32_t>(poses.size()));
    for (size_t i = 0; i < poses.size(); ++i) {
      kestrel_msg_dds__GraphNode_& n = g->nodes._buffer[i];
      const Node& node = slam_->node(static_cast<int>(i));
      n.id = static_cast<int64_t>(i);
      n.stamp = node.stamp;
      rt::fill_pose(n.pose, poses[i]);
      n.words = static_cast<uint32_t>(node.word_ids.size());
    }
    size_t rejected_events = 0;
    for (const auto& e : events) rejected_events += e.accepted ? 0 : 1;
    rt::resize_sequence(g->edges, static_cast<uint32_t>(edges.size() + rejected_events));
    size_t k = 0;
    uint32_t accepted = 0, rejected = 0;
    for (const PoseGraphEdge& e : edges) {
      kestrel_msg_dds__GraphEdge_& m = g->edges._buffer[k++];
      m.from_id = e.from;
      m.to_id = e.to;
      if (e.type == EdgeType::kOdometry) {
        m.type = kestrel_msg_GraphEdge_Constants_ODOMETRY;
      } else if (e.active) {
        m.type = kestrel_msg_GraphEdge_Constants_LOOP;
        ++accepted;
      } else {  // accepted by geometry, switched off later by the consistency check
        m.type = kestrel_msg_GraphEdge_Constants_REJECTED_LOOP;
        ++rejected;
      }
      rt::fill_pose(m.relative, e.T_from_to);
      fill_information(m.information, e.information);
    }
    for (const auto& e : events) {
      if (e.accepted) continue;
      kestrel_msg_dds__GraphEdge_& m = g->edges._buffer[k++];
      m.from_id = e.candidate_node;
      m.to_id = e.query_node;
      m.type = kestrel_msg_GraphEdge_Constants_REJECTED_LOOP;
      rt::fill_pose(m.relative, e.T_candidate_query);
      fill_information(m.information, Matrix6d::Zero());  // no measurement
      ++rejected;
    }
    g->loops_accepted = accepted;
    g->loops_rejected = rejected;
    loops_accepted_ = accepted;
    loops_rejected_ = rejected;
    graph_pub_->publish(g);
  }

  std::string counters() const {
    return "frames " + std::to_string(processed_) + ", keyframes " + std::to_string(keyframes_) + ", nodes " +
           std::to_string(slam_ ? slam_->num_nodes() : 0) + ", loops accepted " + std::to_string(loops_accepted_) +
           " / rejected " + std::to_string(loops_rejected_) + " (by consistency " +
           std::to_string(slam_ ? slam_->loop_counts().rejected_by_consistency : 0) + "), dropped " +
           std::to_string(dropped_) +
           (localized_ ? "" : ", not localized");
  }

  void drop(const Frame& f, const std::string& error) {
    ++dropped_;
    node_->set_status("dropped frame " + std::to_string(f.sequence_number) + ": " + error + " | " + counters());
    if (logged_.size() < kMaxDistinctLogged && logged_.insert(error).second)
      KLOG_WARN(node_->name(), "dropped frame " << f.sequence_number << " (repeats not logged): " << error);
  }

  rt::Node* node_ = nullptr;
  stereo_odometry::StereoOdometryOptions vo_options_;
  GraphSlamOptions slam_options_;
  std::string map_path_, map_frame_, odom_frame_, base_frame_;
  bool save_map_ = false, map_load_failed_ = false, localized_ = true, warned_not_overwriting_ = false;
  int autosave_keyframes_ = 10;
  std::unique_ptr<stereo::Rectifier> rectifier_;
  std::unique_ptr<stereo_odometry::StereoOdometry> vo_;
  std::unique_ptr<GraphSlam> slam_;
  KeyframeCovariance covariance_;
  std::vector<double> signature_;
  Eigen::Isometry3d last_odom_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_map_odom_ = Eigen::Isometry3d::Identity();
  std::set<std::string> logged_;
  uint64_t processed_ = 0, keyframes_ = 0, dropped_ = 0;
  uint32_t loops_accepted_ = 0, loops_rejected_ = 0;
  std::shared_ptr<rt::Publisher<Tf>> tf_pub_;
  std::shared_ptr<rt::Publisher<PoseStamped>> pose_pub_;
  std::shared_ptr<rt::Publisher<Graph>> graph_pub_;
  std::shared_ptr<rt::Subscription<Frame>> sub_;
};

}  // namespace
}  // namespace kestrel::graph_slam

KESTREL_REGISTER_COMPONENT(kestrel::graph_slam::GraphSlamComponent, "graph_slam",
                           "graph SLAM with loop closure: /stereo/frame -> /tf (map -> odom), /slam/pose, /slam/graph");
