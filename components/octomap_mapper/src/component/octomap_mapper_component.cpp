// DDS adapter of the mapper (docs/mapping.md "DDS component"): /stereo/points + /stereo/free_rays
// + a pose (nav_msgs/Odometry T_odom_base or PoseStamped T_map_camera) matched by identical stamps
// -> Mapper::insert -> /map/delta, /map/snapshot, /octomap_full.
#include <Eigen/Geometry>

#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <sstream>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/octomap_mapper/mapper.h"
#include "kestrel/rt/component.h"
#include "kestrel/rt/convert.h"
#include "map_messages.h"

namespace kestrel::octomap_mapper {
namespace {

using Cloud = sensor_msgs_msg_dds__PointCloud2_;
using Odometry = nav_msgs_msg_dds__Odometry_;
using PoseStamped = geometry_msgs_msg_dds__PoseStamped_;
using SteadyClock = std::chrono::steady_clock;

uint64_t random_session() {
  std::random_device rd;  // a session id must differ between starts, so not a fixed seed
  const uint64_t t = static_cast<uint64_t>(SteadyClock::now().time_since_epoch().count());
  const uint64_t s = (static_cast<uint64_t>(rd()) << 32 | rd()) ^ (t * 0x9E3779B97F4A7C15ull);
  return s ? s : 1;
}

Eigen::Isometry3d parse_T_base_camera(const Parameters& p) {
  // Default: optical (z forward, x right, y down) -> body (x forward, y left, z up).
  const std::vector<double> def = {0, 0, 1, -1, 0, 0, 0, -1, 0};
  const std::vector<double> v = p.get_doubles("T_base_camera", def);
  if (v.size() != 9 && v.size() != 16)
    p.fail("T_base_camera", "expected 9 (rotation) or 16 (4x4 row-major) numbers, got " + std::to_string(v.size()));
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const int cols = v.size() == 9 ? 3 : 4;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = v[r * cols + c];
  if (cols == 4) T.translation() = Eigen::Vector3d(v[3], v[7], v[11]);
  for (double x : v)
    if (!std::isfinite(x)) p.fail("T_base_camera", "not finite");
  if ((T.linear() * T.linear().transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 || T.linear().determinant() < 0)
    p.fail("T_base_camera", "rotation part is not a proper rotation matrix");
  return T;
}

class OctomapMapperComponent : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    node_ = &node;
    const Parameters& p = node.params();
    const MapperOptions options = MapperOptions::from_parameters(p);
    points_topic_ = p.get_string("points_topic", "stereo/points");
    const std::string rays_topic = p.get_string("free_rays_topic", "stereo/free_rays");  // "" = no free rays
    rays_topic_ = rays_topic;
    const std::string pose_topic = p.get_string("pose_topic", "odom");
    const std::string camera_pose_topic = p.get_string("camera_pose_topic", "");
    T_base_camera_ = parse_T_base_camera(p);
    match_timeout_s_ = p.get_double("match_timeout_s", 1.0, 0.01, 60.0);
    // A 1280x720 camera at full density is 0.92 M points; a cloud far above that is a broken or
    // rogue publisher, and decoding + ray casting it would stall the map for seconds.
    max_points_ = static_cast<uint64_t>(p.get_int("max_points", 1'000'000, 1, 100'000'000));
    // Integrated stamps remembered for duplicate detection (4096: ~7 min at 10 Hz, ~200 KB). A
    // frame older than all of them cannot be told apart from a replay and is refused.
    stamp_window_ = static_cast<size_t>(p.get_int("stamp_window", 4096, 1, 1'000'000));
    const double snapshot_period = p.get_double("snapshot_period_s", 2.0, 0.05, 3600.0);
    publish_octomap_full_ = p.get_bool("publish_octomap_full", true);
    // Reliable + transient-local like `log` (so readers with log or state QoS both match), but a
    // bounded history: deltas can be ~1 MB each, a 1000-deep history would hold ~1 GB.
    const int delta_history = static_cast<int>(p.get_int("delta_history", 64, 1, 1000));
    use_rays_ = !rays_topic.empty();
    // Clouds are best effort by default (a late cloud is worth less than the next one); a
    // lossless pipeline (lockstep, record/replay equality) asks for `state` or `keep_all`.
    const rt::Qos cloud_qos = rt::Qos::by_name(p.get_choice("input_qos", "sensor", {"sensor", "state", "keep_all"}));

    mapper_ = std::make_unique<Mapper>(options);  // may load load_path (a file read)
    session_ = random_session();

    delta_pub_ = node.create_publisher<DeltaMsg>("map/delta", rt::Qos{true, true, delta_history});
    snapshot_pub_ = node.create_publisher<SnapshotMsg>("map/snapshot", rt::Qos::map());
    if (publish_octomap_full_) octomap_pub_ = node.create_publisher<OctomapMsg>("octomap_full", rt::Qos::map());

    points_sub_ = node.create_subscription<Cloud>(points_topic_, cloud_qos,
                                                  [this](const rt::MessagePtr<Cloud>& m) { on_cloud(m, false); });
    if (use_rays_)
      rays_sub_ = node.create_subscription<Cloud>(rays_topic, cloud_qos,
                                                  [this](const rt::MessagePtr<Cloud>& m) { on_cloud(m, true); });
    if (!camera_pose_topic.empty()) {
      camera_pose_sub_ = node.create_subscription<PoseStamped>(
          camera_pose_topic, rt::Qos::state(), [this](const rt::MessagePtr<PoseStamped>& m) {
            on_pose(rt::to_ns(m->header.stamp), m->pose, "camera_pose", false);
          });
    } else {
      odom_sub_ = node.create_subscription<Odometry>(pose_topic, rt::Qos::state(), [this](const rt::MessagePtr<Odometry>& m) {
        on_pose(rt::to_ns(m->header.stamp), m->pose.pose, "odom", true);
      });
    }
    node.create_timer(snapshot_period, [this] {
      if (mapper_->sequence() != last_snapshot_sequence_ || session_ != last_snapshot_session_) publish_snapshot();
    });
    node.create_timer(0.1, [this] { housekeeping(); });
    KLOG_INFO(node.name(), "session " << session_ << ", resolution " << options.resolution << " m, delta history "
                                      << delta_history << ", max " << max_points_ << " points, pose from "
                                      << (camera_pose_topic.empty() ? pose_topic : camera_pose_topic));
  }

  void activate() override {
    // State 0 (empty or loaded) right away, so replicas and `kestrel map save` never wait a period.
    node_->strand().post([this] { publish_snapshot(); });
  }

  void shutdown() override {
    if (!mapper_) return;
    try {
      mapper_->wait_for_rebuild();
      if (!mapper_->options().autosave_path.empty()) {
        mapper_->save(mapper_->options().autosave_path);
        KLOG_INFO(node_->name(), "saved map (" << mapper_->tree().getNumLeafNodes() << " leaves) to "
                                               << mapper_->options().autosave_path);
      }
    } catch (const std::exception& e) {
      KLOG_ERROR(node_->name(), "final autosave failed: " << e.what());
    }
  }

 private:
  struct Pending {
    rt::MessagePtr<Cloud> points, rays;
    SteadyClock::time_point first_seen;
  };
  struct PoseEntry {
    Eigen::Isometry3d T_map_camera;
    SteadyClock::time_point seen;
  };

  // Shape, size and stamp are checked on arrival, so a refused cloud is never buffered.
  void on_cloud(const rt::MessagePtr<Cloud>& msg, bool is_rays) {
    const int64_t stamp = rt::to_ns(msg->header.stamp);
    const std::string& source = is_rays ? rays_topic_ : points_topic_;
    try {
      check_shape(*msg, source);
      check_stamp(stamp, source);
      auto it = clouds_.find(stamp);
      if (it == clouds_.end()) it = clouds_.emplace(stamp, Pending{nullptr, nullptr, SteadyClock::now()}).first;
      rt::MessagePtr<Cloud>& slot = is_rays ? it->second.rays : it->second.points;
      if (slot)  // the first one waits for its pose; a second copy would only replace it
        throw InputError(source, "header.stamp", "duplicate stamp " + std::to_string(stamp) + " ns of a waiting cloud");
      slot = msg;
    } catch (const InputError& e) {
      reject(e.what());
      return;
    }
    try_insert(stamp);
  }

  // width * height must be within max_points and agree with row_step and the data length: cloud_xyz
  // reads points contiguously (row_step = width * point_step) and would otherwise reserve for the
  // declared count.
  void check_shape(const Cloud& c, const std::string& source) const {
    const uint64_t n = static_cast<uint64_t>(c.width) * c.height;
    if (n > max_points_)
      throw InputError(source, "width*height",
                       std::to_string(c.width) + "x" + std::to_string(c.height) + " = " + std::to_string(n) +
                           " points exceeds max_points " + std::to_string(max_points_));
    if (static_cast<uint64_t>(c.row_step) != static_cast<uint64_t>(c.width) * c.point_step)
      throw InputError(source, "row_step",
                       std::to_string(c.row_step) + " differs from width * point_step = " +
                           std::to_string(static_cast<uint64_t>(c.width) * c.point_step));
    if (c.data._length != static_cast<uint64_t>(c.row_step) * c.height)
      throw InputError(source, "data",
                       "holds " + std::to_string(c.data._length) + " bytes, row_step * height = " +
                           std::to_string(static_cast<uint64_t>(c.row_step) * c.height));
  }

  // Late frames (older than the newest integrated one) are integrated: log-odds updates commute
  // except at the clamping bounds, the pose is the one stamped with the frame, and the delta
  // stream is ordered by map sequence, not stamp. A frame whose stamp was already integrated
  // would count the same evidence twice, so it is refused; so is one older than the whole window.
  bool older_than_window(int64_t stamp) const {
    return integrated_stamps_.size() >= stamp_window_ && stamp < *integrated_stamps_.begin();
  }
  bool stamp_known_or_too_old(int64_t stamp) const { return integrated_stamps_.count(stamp) || older_than_window(stamp); }
  void check_stamp(int64_t stamp, const std::string& source) const {
    if (integrated_stamps_.count(stamp))
      throw InputError(source, "header.stamp", "duplicate stamp " + std::to_string(stamp) + " ns: frame already integrated");
    if (older_than_window(stamp))
      throw InputError(source, "header.stamp",
                       "stamp " + std::to_string(stamp) + " ns is older than the last " +
                           std::to_string(stamp_window_) + " integrated frames (replay or clock reset?)");
  }

  void on_pose(int64_t stamp, const geometry_msgs_msg_dds__Pose_& pose, const char* source, bool is_body_pose) {
    if (stamp_known_or_too_old(stamp)) {  // its cloud would be refused: never buffer it
      ++stale_poses_;
      return;
    }
    try {
      const Eigen::Isometry3d T = rt::to_isometry(pose, source);
      // map = odom: without SLAM the odometry frame is the map frame.
      poses_[stamp] = PoseEntry{is_body_pose ? T * T_base_camera_ : T, SteadyClock::now()};
      while (poses_.size() > 512) poses_.erase(poses_.begin());
    } catch (const InputError& e) {
      reject(e.what());
      return;
    }
    try_insert(stamp);
  }

  void try_insert(int64_t stamp) {
    auto c = clouds_.find(stamp);
    auto p = poses_.find(stamp);
    if (c == clouds_.end() || p == poses_.end() || !c->second.points || (use_rays_ && !c->second.rays)) return;
    const Pending frame = c->second;
    const Eigen::Isometry3d T = p->second.T_map_camera;
    clouds_.erase(c);
    poses_.erase(p);
    insert(stamp, frame, T);
  }

  static std::vector<Eigen::Vector3f> decode(const Cloud& cloud, const char* source, size_t* skipped) {
    std::vector<Eigen::Vector3f> v = rt::cloud_xyz(cloud, source);
    const size_t n = static_cast<size_t>(cloud.width) * cloud.height;
    if (v.size() < n) {
      // stereo_depth publishes only valid points (is_dense); NaN in a dense cloud is a broken peer.
      if (cloud.is_dense)
        throw InputError(source, "data", std::to_string(n - v.size()) + " non-finite points in an is_dense cloud");
      *skipped += n - v.size();
    }
    return v;
  }

  void insert(int64_t stamp, const Pending& frame, const Eigen::Isometry3d& T_map_camera) {
    try {
      rt::ScopedTimer total(node_->timing("total"));
      std::vector<Eigen::Vector3f> points, rays;
      {
        rt::ScopedTimer t(node_->timing("decode"));
        points = decode(*frame.points, points_topic_.c_str(), &skipped_points_);
        if (frame.rays) rays = decode(*frame.rays, rays_topic_.c_str(), &skipped_points_);
      }
      InsertResult r;
      {
        rt::ScopedTimer t(node_->timing("insert"));
        r = mapper_->insert(points, rays, T_map_camera, -1);
      }
      ++frames_;
      if (stamp < newest_stamp_ns_) ++late_;
      newest_stamp_ns_ = std::max(newest_stamp_ns_, stamp);
      integrated_stamps_.insert(stamp);
      if (integrated_stamps_.size() > stamp_window_) integrated_stamps_.erase(integrated_stamps_.begin());
      if (r.rebuilt || r.delta.requires_snapshot) {
        session_ = random_session();  // discontinuity: replicas resynchronise from the snapshot below
        publish_snapshot();
      } else {
        rt::ScopedTimer t(node_->timing("publish_delta"));
        auto msg = rt::make_message<DeltaMsg>();
        fill_delta_msg(*msg, r.delta, session_, stamp);
        delta_pub_->publish(msg);
        last_delta_leaves_ = r.delta.records.size();
      }
      if (mapper_->maybe_autosave()) KLOG_INFO(node_->name(), "autosaved " << mapper_->options().autosave_path);
      update_status();
    } catch (const InputError& e) {
      reject(e.what());
    } catch (const std::exception& e) {  // never take the process down for one frame
      reject(std::string("insert failed: ") + e.what());
    }
  }

  void publish_snapshot() {
    try {
      rt::ScopedTimer t(node_->timing("snapshot"));
      const OctreeSnapshot snap = mapper_->snapshot(false);
      auto msg = rt::make_message<SnapshotMsg>();
      fill_snapshot_msg(*msg, snap, session_, newest_stamp_ns_);
      snapshot_pub_->publish(msg);
      if (octomap_pub_) {
        auto full = rt::make_message<OctomapMsg>();
        fill_octomap_msg(*full, snap, newest_stamp_ns_);
        octomap_pub_->publish(full);
      }
      last_snapshot_sequence_ = snap.sequence;
      last_snapshot_session_ = session_;
      last_snapshot_bytes_ = snap.data.size();
      update_status();
    } catch (const std::exception& e) {
      reject(std::string("snapshot failed: ") + e.what());
    }
  }

  void housekeeping() {
    const auto now = SteadyClock::now();
    const auto timeout = std::chrono::duration<double>(match_timeout_s_);
    size_t dropped = 0;
    for (auto it = clouds_.begin(); it != clouds_.end();) {
      if (now - it->second.first_seen > timeout) {
        it = clouds_.erase(it);
        ++dropped;
      } else {
        ++it;
      }
    }
    // Poses may come faster than clouds: old unmatched poses are simply forgotten.
    for (auto it = poses_.begin(); it != poses_.end();)
      it = now - it->second.seen > timeout ? poses_.erase(it) : std::next(it);
    if (dropped) {
      unmatched_ += dropped;
      KLOG_WARN(node_->name(), "dropped " << dropped << " cloud(s) with no matching pose/free rays within "
                                          << match_timeout_s_ << " s (" << unmatched_ << " total)");
      update_status();
    }
    try {
      if (auto d = mapper_->poll_rebuild()) {
        session_ = random_session();
        publish_snapshot();
      }
      mapper_->maybe_autosave();
    } catch (const std::exception& e) {
      reject(std::string("housekeeping: ") + e.what());
    }
  }

  void reject(const std::string& what) {
    ++rejected_;
    KLOG_WARN(node_->name(), "dropped input: " << what);
    last_error_ = what;
    update_status();
  }

  void update_status() {
    std::ostringstream s;
    s << "frames " << frames_ << ", seq " << mapper_->sequence() << ", leaves " << mapper_->tree().getNumLeafNodes()
      << ", last delta " << last_delta_leaves_ << " leaves, snapshot " << last_snapshot_bytes_ << " B";
    if (unmatched_) s << ", unmatched " << unmatched_;
    if (late_) s << ", late " << late_;
    if (stale_poses_) s << ", stale poses " << stale_poses_;
    if (skipped_points_) s << ", skipped non-finite " << skipped_points_;
    if (rejected_) s << ", rejected " << rejected_ << " (last: " << last_error_ << ")";
    node_->set_status(s.str());
  }

  rt::Node* node_ = nullptr;
  std::unique_ptr<Mapper> mapper_;
  Eigen::Isometry3d T_base_camera_ = Eigen::Isometry3d::Identity();
  double match_timeout_s_ = 1.0;
  uint64_t max_points_ = 0;
  std::string points_topic_, rays_topic_;
  size_t stamp_window_ = 0;
  std::set<int64_t> integrated_stamps_;  // the newest stamp_window_ integrated frames
  bool use_rays_ = true;
  bool publish_octomap_full_ = true;
  uint64_t session_ = 0;
  std::map<int64_t, Pending> clouds_;
  std::map<int64_t, PoseEntry> poses_;
  int64_t newest_stamp_ns_ = 0;
  uint64_t frames_ = 0, unmatched_ = 0, rejected_ = 0, late_ = 0, stale_poses_ = 0, last_snapshot_sequence_ = ~0ull, last_snapshot_session_ = 0;
  size_t skipped_points_ = 0, last_delta_leaves_ = 0, last_snapshot_bytes_ = 0;
  std::string last_error_;
  std::shared_ptr<rt::Publisher<DeltaMsg>> delta_pub_;
  std::shared_ptr<rt::Publisher<SnapshotMsg>> snapshot_pub_;
  std::shared_ptr<rt::Publisher<OctomapMsg>> octomap_pub_;
  std::shared_ptr<rt::Subscription<Cloud>> points_sub_, rays_sub_;
  std::shared_ptr<rt::Subscription<Odometry>> odom_sub_;
  std::shared_ptr<rt::Subscription<PoseStamped>> camera_pose_sub_;
};

}  // namespace
}  // namespace kestrel::octomap_mapper

KESTREL_REGISTER_COMPONENT(kestrel::octomap_mapper::OctomapMapperComponent, "octomap_mapper",
                           "stereo clouds + odometry -> OctoMap; publishes /map/delta, /map/snapshot, /octomap_full");
