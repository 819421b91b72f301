// sim_camera: the DDS adapter of the stereo simulator (World + StereoRenderer).
//
// Publishes /stereo/frame (kestrel StereoFrame_, rectified mono8 pair + both CameraInfos),
// /sim/ground_truth (nav_msgs Odometry, T_map_base_link) and optionally /stereo/depth_gt
// (Image 32FC1, metres, +inf = sky), all with the same stamp.
//
// Sim time: frame k has stamp epoch + k / rate_hz (integer nanoseconds) and is rendered at
// t = (stamp - epoch) seconds, so a subscriber can re-render any frame bit-exactly from its
// ground-truth pose and stamp. The camera is body-aligned at base_link (T_base_camera = I in
// the renderer's body-aligned convention), as in `kestrel sim sequence`.
//
// Modes: `trajectory` flies the world's scripted trajectory (or a `trajectory` file) open loop;
// `vehicle` renders at the newest pose received on /sim/vehicle_pose (closed loop).
// Pacing: a timer at rate_hz, or (lockstep) the pipeline's acknowledgement: the next frame is
// published only after a message on `ack_topic` carries the last frame's stamp (header.stamp,
// or PlannerStatus.source_stamp), or after `ack_timeout_s` (counted, logged) so it never hangs.
#include <cmath>
#include <limits>
#include <memory>
#include <string>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/rt/component.h"
#include "kestrel/rt/convert.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/trajectory.h"
#include "kestrel/stereo_sim/world.h"

namespace kestrel::sim {
namespace {

using Frame = kestrel_msg_dds__StereoFrame_;
using Odometry = nav_msgs_msg_dds__Odometry_;
using PoseStamped = geometry_msgs_msg_dds__PoseStamped_;
using PlannerStatus = kestrel_msg_dds__PlannerStatus_;
using Image = sensor_msgs_msg_dds__Image_;

constexpr const char* kCameraFrame = "camera_left_optical_frame";

class SimCameraComponent : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    node_ = &node;
    const Parameters& p = node.params();
    const std::string world_name = p.get_string("world", "experiment1");
    rate_hz_ = p.get_double("rate_hz", 20.0, 0.01, 1000.0);
    const StereoCalibration calib = read_calibration(p);
    RenderOptions options;
    options.noise_sigma = p.get_double("noise_sigma", 0.0, 0.0, 255.0);
    options.noise_seed = static_cast<uint64_t>(p.get_int("seed", 0, 0));
    options.gain = p.get_double("gain", 1.0, 1e-3, 100.0);
    options.threads = static_cast<int>(p.get_int("threads", 0, 0, 256));
    // Beyond this a ray sees sky (`kestrel mission run` renders with 60 m: no aliased far ground).
    options.max_range = p.get_double("max_range_m", options.max_range, 0.1, 1e6);
    const std::string mode = p.get_choice("mode", "trajectory", {"trajectory", "vehicle"});
    vehicle_mode_ = mode == "vehicle";
    const std::string trajectory_file = p.get_string("trajectory", "");
    const double duration = p.get_double("duration_s", 0.0, 0.0, 1e7);  // 0 = the trajectory's
    exit_at_end_ = p.get_bool("exit_at_end", true);
    epoch_ns_ = std::llround(p.get_double("epoch_s", 0.0, 0.0, 1e9) * 1e9);
    lockstep_ = p.get_bool("lockstep", false);
    const std::string ack_topic = p.get_string("ack_topic", "/odom");
    const bool status_topic = ack_topic.size() >= 6 && ack_topic.compare(ack_topic.size() - 6, 6, "status") == 0;
    const std::string ack_type =
        p.get_choice("ack_type", status_topic ? "planner_status" : "odometry",
                     {"odometry", "planner_status", "pose_stamped", "stereo_frame"});
    ack_timeout_s_ = p.get_double("ack_timeout_s", 2.0, 0.01, 3600.0);
    wait_subscribers_ = static_cast<uint32_t>(p.get_int("wait_for_subscribers", lockstep_ ? 1 : 0, 0, 100));
    const std::string qos_name = p.get_choice("qos", "sensor", {"sensor", "state", "keep_all"});
    publish_depth_ = p.get_bool("publish_depth", false);
    // Transport benchmarks only: render the first frame once and republish its pixels (with
    // new stamps and poses), so the frame rate measures DDS rather than the renderer.
    reuse_render_ = p.get_bool("reuse_render", false);

    try {
      world_ = std::make_unique<World>(World::load(resolve_world_path(world_name)));
    } catch (const InputError& e) {
      if (e.field() == "world") p.fail("world", e.what());  // no such file / shipped world
      throw;                                                // an error inside the world file names it
    }
    if (!vehicle_mode_) {
      TrajectorySpec spec = world_->trajectory();
      if (!trajectory_file.empty()) spec = load_trajectory_file(trajectory_file);
      try {
        trajectory_ = std::make_unique<ScriptedTrajectory>(spec);
      } catch (const std::invalid_argument& e) {
        p.fail(trajectory_file.empty() ? "world" : "trajectory", std::string("trajectory: ") + e.what());
      }
      const double end_s = duration > 0.0 ? duration : trajectory_->duration();
      last_index_ = static_cast<uint64_t>(std::floor(end_s * rate_hz_ + 1e-9));
    } else if (p.has("trajectory")) {
      p.fail("trajectory", "only used in mode: trajectory");
    }
    renderer_ = std::make_unique<StereoRenderer>(*world_, calib, options);

    rt::Qos qos = qos_name == "keep_all" ? rt::Qos::keep_all() : rt::Qos::by_name(qos_name);
    frame_pub_ = node.create_publisher<Frame>("/stereo/frame", qos);
    truth_pub_ = node.create_publisher<Odometry>("/sim/ground_truth", rt::Qos::state());
    if (publish_depth_) depth_pub_ = node.create_publisher<Image>("/stereo/depth_gt", qos);

    if (vehicle_mode_) {
      vehicle_sub_ = node.create_subscription<PoseStamped>(
          "/sim/vehicle_pose", rt::Qos::state(), [this](const rt::MessagePtr<PoseStamped>& m) { on_vehicle_pose(*m); });
    }
    if (lockstep_) {
      const rt::Qos ack_qos = rt::Qos::state();
      if (ack_type == "odometry")
        ack_odom_ = node.create_subscription<Odometry>(
            ack_topic, ack_qos, [this](const rt::MessagePtr<Odometry>& m) { on_ack(rt::to_ns(m->header.stamp)); });
      else if (ack_type == "planner_status")
        ack_status_ = node.create_subscription<PlannerStatus>(
            ack_topic, ack_qos,
            [this](const rt::MessagePtr<PlannerStatus>& m) { on_ack(rt::to_ns(m->source_stamp)); });
      else if (ack_type == "pose_stamped" && vehicle_mode_ && node.resolve(ack_topic) == node.resolve("/sim/vehicle_pose"))
        pose_is_ack_ = true;  // one subscription: the new pose must be in before the next frame renders
      else if (ack_type == "pose_stamped")
        ack_pose_ = node.create_subscription<PoseStamped>(
            ack_topic, ack_qos, [this](const rt::MessagePtr<PoseStamped>& m) { on_ack(rt::to_ns(m->header.stamp)); });
      else
        ack_frame_ = node.create_subscription<Frame>(
            ack_topic, rt::Qos::sensor(), [this](const rt::MessagePtr<Frame>& m) { on_ack(rt::to_ns(m->header.stamp)); });
      // Polls for the first publication and the ack timeout; frames follow acks immediately.
      node.create_timer(std::min(0.02, ack_timeout_s_ / 4.0), [this] { lockstep_tick(); });
    } else {
      node.create_timer(1.0 / rate_hz_, [this] { free_run_tick(); });
    }
    KLOG_INFO(node.name(), "world " << world_->name() << ", " << calib.width << "x" << calib.height << " fx "
                                    << calib.fx << " B " << calib.baseline_m << ", " << rate_hz_ << " Hz, mode " << mode
                                    << (lockstep_ ? ", lockstep on " + ack_topic + " (" + ack_type + ")" : "")
                                    << ", qos " << qos_name
                                    << (vehicle_mode_ ? "" : ", " + std::to_string(last_index_ + 1) + " frames"));
  }

  void shutdown() override {
    if (next_index_ > 1) {
      const double wall_s = static_cast<double>(published_mono_ns_ - first_mono_ns_) * 1e-9;
      KLOG_INFO(node_->name(), "published " << next_index_ << " frames in " << wall_s << " s ("
                                            << static_cast<double>(next_index_ - 1) / wall_s << " frames/s)");
    }
    if (timeouts_)
      KLOG_INFO(node_->name(), "lockstep: " << timeouts_ << " ack timeouts over " << next_index_ << " frames");
  }

 private:
  static StereoCalibration read_calibration(const Parameters& p) {
    const std::string calib_file = p.get_string("calib", "");
    const long w = p.get_int("width", 640, 8, 8192);
    const long h = p.get_int("height", 480, 8, 8192);
    const double fov = p.get_double("fov_deg", 0.0, 0.0, 179.0);  // 0 = fx = fy = 420 px
    const double baseline = p.get_double("baseline", 0.23, 1e-4, 100.0);
    if (!calib_file.empty()) {
      for (const char* key : {"width", "height", "fov_deg", "baseline"})
        if (p.has(key)) p.fail(key, "cannot be combined with calib");
      StereoCalibration c = StereoCalibration::load(calib_file);
      if (!c.rectified) p.fail("calib", "the simulator renders rectified images: calibration must be rectified");
      return c;
    }
    StereoCalibration c = default_sim_calibration(static_cast<int>(w), static_cast<int>(h), fov);
    c.baseline_m = baseline;
    c.fill_rectified_projections();
    return c;
  }

  bool subscribers_ready() const {
    return wait_subscribers_ == 0 ||
           frame_pub_->remote_subscribers() + frame_pub_->local_subscribers() >= wait_subscribers_;
  }

  void free_run_tick() {
    if (finished_) return;
    if (next_index_ == 0 && !subscribers_ready()) return;
    // The runtime's timer posts a tick every period even while a render is still running, so
    // when rendering is slower than rate_hz the ticks queue up behind it. They then run back to
    // back right after a publish: skip those, so a render-bound camera runs at its render rate
    // and never builds a backlog.
    const int64_t since_last = rt::Clock::monotonic_ns() - published_mono_ns_;
    if (next_index_ > 0 && static_cast<double>(since_last) * 1e-9 < std::min(1e-3, 0.25 / rate_hz_)) return;
    publish_next();
  }

  void lockstep_tick() {
    if (finished_) return;
    const int64_t now = rt::Clock::monotonic_ns();
    if (!awaiting_ack_) {
      if (next_index_ == 0 && !subscribers_ready()) return;
      publish_next();
      return;
    }
    if (static_cast<double>(now - sent_mono_ns_) * 1e-9 > ack_timeout_s_) {
      ++timeouts_;
      KLOG_WARN(node_->name(), "no ack for stamp " << last_stamp_ns_ << " within " << ack_timeout_s_
                                                   << " s; publishing the next frame (" << timeouts_
                                                   << " timeouts)");
      awaiting_ack_ = false;
      publish_next();
    }
  }

  void on_ack(int64_t stamp_ns) {
    if (!awaiting_ack_ || stamp_ns != last_stamp_ns_) return;  // stale or foreign stamps
    awaiting_ack_ = false;
    publish_next();
  }

  void on_vehicle_pose(const PoseStamped& m) {
    try {
      vehicle_pose_ = rt::to_isometry(m.pose, "/sim/vehicle_pose.pose");
      have_vehicle_pose_ = true;
      if (pose_is_ack_) on_ack(rt::to_ns(m.header.stamp));
    } catch (const InputError& e) {
      KLOG_WARN(node_->name(), "dropped vehicle pose: " << e.what());
      node_->set_status(std::string("bad vehicle pose: ") + e.what());
    }
  }

  // Renders and publishes frame next_index_ (or ends the run after the last one).
  void publish_next() {
    if (!vehicle_mode_ && next_index_ > last_index_) {
      finished_ = true;
      node_->set_status("trajectory finished after " + std::to_string(next_index_) + " frames");
      if (exit_at_end_) {
        KLOG_INFO(node_->name(), "trajectory finished (" << next_index_ << " frames); shutting down");
        node_->request_shutdown(0);
      }
      return;
    }
    if (vehicle_mode_ && !have_vehicle_pose_) {
      node_->set_status("waiting for /sim/vehicle_pose");
      return;
    }
    const uint64_t k = next_index_;
    const int64_t stamp_ns = epoch_ns_ + std::llround(static_cast<double>(k) * 1e9 / rate_hz_);
    const double t = static_cast<double>(stamp_ns - epoch_ns_) * 1e-9;
    const Eigen::Isometry3d T_map_base = vehicle_mode_ ? vehicle_pose_ : trajectory_->pose(t);

    if (!reuse_render_ || k == 0) {
      rt::ScopedTimer timer(node_->timing("render"));
      rendered_ = renderer_->render(T_map_base, t);
    }
    const StereoFrame& rendered = rendered_;
    rt::ScopedTimer timer(node_->timing("publish"));
    const StereoCalibration& calib = renderer_->calibration();
    auto frame = rt::make_message<Frame>();
    rt::fill_stereo_frame(*frame, rendered.left, rendered.right, calib, stamp_ns, k, kCameraFrame);

    auto truth = rt::make_message<Odometry>();
    rt::fill_header(truth->header, stamp_ns, "map");
    rt::set_string(truth->child_frame_id, "base_link");
    rt::fill_pose(truth->pose.pose, T_map_base);
    if (!vehicle_mode_) fill_twist(*truth, T_map_base, t);

    frame_pub_->publish(frame);
    truth_pub_->publish(truth);
    if (depth_pub_) {
      auto depth = rt::make_message<Image>();
      rt::fill_image(*depth, rendered.depth, stamp_ns, kCameraFrame);
      depth_pub_->publish(depth);
    }
    node_->clock().observe(stamp_ns);
    last_stamp_ns_ = stamp_ns;
    ++next_index_;
    if (lockstep_) {
      awaiting_ack_ = true;
      sent_mono_ns_ = rt::Clock::monotonic_ns();
    }
    published_mono_ns_ = rt::Clock::monotonic_ns();
    if (k == 0) first_mono_ns_ = published_mono_ns_;
    node_->set_status("frame " + std::to_string(k) + " t=" + std::to_string(t));
  }

  // Body-frame twist (nav_msgs convention: twist in child_frame_id) of the scripted trajectory.
  void fill_twist(Odometry& odom, const Eigen::Isometry3d& T_map_base, double t) const {
    const Eigen::Vector3d v_body = T_map_base.linear().transpose() * trajectory_->velocity(t);
    const double h = 1e-3;
    const double t0 = std::max(0.0, t - h), t1 = std::min(trajectory_->duration(), t + h);
    double yaw_rate = 0.0;
    if (t1 > t0) yaw_rate = std::remainder(trajectory_->yaw(t1) - trajectory_->yaw(t0), 2.0 * M_PI) / (t1 - t0);
    odom.twist.twist.linear.x = v_body.x();
    odom.twist.twist.linear.y = v_body.y();
    odom.twist.twist.linear.z = v_body.z();
    // Yaw about map z expressed in the body frame (pitch is fixed, roll 0).
    const Eigen::Vector3d w_body = T_map_base.linear().transpose() * Eigen::Vector3d(0, 0, yaw_rate);
    odom.twist.twist.angular.x = w_body.x();
    odom.twist.twist.angular.y = w_body.y();
    odom.twist.twist.angular.z = w_body.z();
  }

  rt::Node* node_ = nullptr;
  std::unique_ptr<World> world_;
  std::unique_ptr<ScriptedTrajectory> trajectory_;
  std::unique_ptr<StereoRenderer> renderer_;
  StereoFrame rendered_;
  std::shared_ptr<rt::Publisher<Frame>> frame_pub_;
  std::shared_ptr<rt::Publisher<Odometry>> truth_pub_;
  std::shared_ptr<rt::Publisher<Image>> depth_pub_;
  std::shared_ptr<rt::Subscription<PoseStamped>> vehicle_sub_, ack_pose_;
  std::shared_ptr<rt::Subscription<Odometry>> ack_odom_;
  std::shared_ptr<rt::Subscription<PlannerStatus>> ack_status_;
  std::shared_ptr<rt::Subscription<Frame>> ack_frame_;
  double rate_hz_ = 20.0;
  bool pose_is_ack_ = false;  // lockstep on the vehicle pose itself (vehicle_sim)
  bool vehicle_mode_ = false, exit_at_end_ = true, lockstep_ = false, publish_depth_ = false, reuse_render_ = false;
  double ack_timeout_s_ = 2.0;
  uint32_t wait_subscribers_ = 0;
  int64_t epoch_ns_ = 0;
  uint64_t last_index_ = 0, next_index_ = 0, timeouts_ = 0;
  bool finished_ = false, awaiting_ack_ = false, have_vehicle_pose_ = false;
  int64_t last_stamp_ns_ = std::numeric_limits<int64_t>::min(), sent_mono_ns_ = 0, published_mono_ns_ = 0,
          first_mono_ns_ = 0;
  Eigen::Isometry3d vehicle_pose_ = Eigen::Isometry3d::Identity();
};

}  // namespace
}  // namespace kestrel::sim

KESTREL_REGISTER_COMPONENT(kestrel::sim::SimCameraComponent, "sim_camera",
                           "simulated stereo camera: renders a world along a trajectory or at a vehicle pose");
