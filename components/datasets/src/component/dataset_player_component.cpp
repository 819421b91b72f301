// dataset_player: plays a EuRoC/KITTI folder (kestrel::datasets::StereoSource) onto DDS.
//
// Publishes /stereo/frame (StereoFrame_: mono8 left/right, CameraInfos from the source's
// calibration: raw K/D/R/P for EuRoC so stereo_depth rectifies, rectified=false; one stamp =
// the sample's t_ns; frame_id camera_left_optical_frame) and /dataset/ground_truth (Odometry,
// header.frame_id "map" = the dataset's world frame, child "base_link" = the dataset's body
// frame: EuRoC IMU/body, KITTI left camera), interpolated at the frame stamp.
//
// The source runs on its own thread, started in activate() and joined in deactivate(), because
// reading and pacing block (PNG decode, realtime sleeps, lockstep waits). Pacing is
// PlaybackClock: realtime | xN | lockstep | fast. Lockstep releases frame k+1 when a message on
// `ack_topic` carries frame k's stamp (Odometry/PoseStamped header.stamp or
// PlannerStatus.source_stamp), or after `ack_timeout_s` (counted and logged, so a dead
// consumer never hangs the player). Bad frames follow on_error: skip logs and goes on, stop
// ends the stream (and exit_at_end then requests exit code 3).
#include "dataset_player_component.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "kestrel/common/log.h"
#include "kestrel/rt/convert.h"

namespace kestrel::datasets {
namespace {

using Frame = kestrel_msg_dds__StereoFrame_;
using Odometry = nav_msgs_msg_dds__Odometry_;
using PlannerStatus = kestrel_msg_dds__PlannerStatus_;
using PoseStamped = geometry_msgs_msg_dds__PoseStamped_;

constexpr const char* kCameraFrame = "camera_left_optical_frame";

// Ground truth at t (s): linear/slerp interpolation between the bracketing poses when they are
// at most max_gap_s apart, else the nearest pose if it is within max_gap_s; false otherwise.
bool pose_at(const Trajectory& gt, double t, double max_gap_s, Eigen::Isometry3d* T) {
  if (gt.empty()) return false;
  auto hi = std::lower_bound(gt.begin(), gt.end(), t, [](const StampedPose& p, double v) { return p.t < v; });
  if (hi == gt.begin() || hi == gt.end()) {
    const StampedPose& p = hi == gt.end() ? gt.back() : gt.front();
    if (std::abs(p.t - t) > max_gap_s) return false;
    *T = p.T_world_body;
    return true;
  }
  const StampedPose& a = *(hi - 1);
  const StampedPose& b = *hi;
  if (b.t - a.t > max_gap_s) {
    const StampedPose& p = (t - a.t < b.t - t) ? a : b;
    if (std::abs(p.t - t) > max_gap_s) return false;
    *T = p.T_world_body;
    return true;
  }
  const double s = b.t > a.t ? (t - a.t) / (b.t - a.t) : 0.0;
  const Eigen::Quaterniond qa(a.T_world_body.rotation()), qb(b.T_world_body.rotation());
  *T = Eigen::Isometry3d::Identity();
  T->linear() = qa.slerp(s, qb).toRotationMatrix();
  T->translation() = (1 - s) * a.T_world_body.translation() + s * b.T_world_body.translation();
  return true;
}

}  // namespace

DatasetPlayerComponent::~DatasetPlayerComponent() { stop_thread(); }

void DatasetPlayerComponent::configure(rt::Node& node) {
  node_ = &node;
  const Parameters& p = node.params();
  path_ = p.get_string("path", "");
  if (path_.empty()) throw InputError(p.source(), "path", "required: the dataset folder (EuRoC or KITTI)");
  options_.format = p.get_choice("format", "auto", {"auto", "euroc", "kitti"});
  options_.on_error = parse_error_policy(p.get_choice("on_error", "skip", {"skip", "stop"}));
  options_.ground_truth_path = p.get_string("ground_truth", "");
  const std::string mode = p.get_string("mode", "realtime");
  try {
    playback_ = parse_playback_mode(mode);
  } catch (const std::invalid_argument& e) {
    p.fail("mode", e.what());
  }
  lockstep_ = playback_.mode == PlaybackMode::kLockstep;
  const double ack_timeout_s = p.get_double("ack_timeout_s", 5.0, 0.01, 3600.0);
  playback_.lockstep_timeout_ns = static_cast<int64_t>(ack_timeout_s * 1e9);
  const std::string ack_topic = p.get_string("ack_topic", "/odom");
  const bool status_topic = ack_topic.size() >= 6 && ack_topic.compare(ack_topic.size() - 6, 6, "status") == 0;
  const std::string ack_type = p.get_choice("ack_type", status_topic ? "planner_status" : "odometry",
                                            {"odometry", "planner_status", "pose_stamped"});
  loop_ = p.get_bool("loop", false);
  exit_at_end_ = p.get_bool("exit_at_end", false);
  publish_ground_truth_ = p.get_bool("publish_ground_truth", true);
  gt_max_gap_s_ = p.get_double("ground_truth_max_gap_s", 0.1, 0.0, 10.0);
  wait_subscribers_ = static_cast<uint32_t>(p.get_int("wait_for_subscribers", lockstep_ ? 1 : 0, 0, 100));
  const std::string qos = p.get_choice("qos", "sensor", {"sensor", "state", "keep_all"});

  // Opening indexes the folder (ms, no image decode): bad datasets fail here, at configure.
  source_ = open_stereo_source(path_, options_);
  clock_ = std::make_unique<PlaybackClock>(playback_);

  frame_pub_ = node.create_publisher<Frame>("stereo/frame", rt::Qos::by_name(qos));
  gt_pub_ = node.create_publisher<Odometry>("dataset/ground_truth", rt::Qos::state());
  if (lockstep_) {
    const rt::Qos ack_qos = rt::Qos::state();
    if (ack_type == "odometry")
      ack_sub_ = node.create_subscription<Odometry>(
          ack_topic, ack_qos, [this](const rt::MessagePtr<Odometry>& m) { on_ack(rt::to_ns(m->header.stamp)); });
    else if (ack_type == "planner_status")
      ack_sub_ = node.create_subscription<PlannerStatus>(
          ack_topic, ack_qos, [this](const rt::MessagePtr<PlannerStatus>& m) { on_ack(rt::to_ns(m->source_stamp)); });
    else
      ack_sub_ = node.create_subscription<PoseStamped>(
          ack_topic, ack_qos, [this](const rt::MessagePtr<PoseStamped>& m) { on_ack(rt::to_ns(m->header.stamp)); });
  }
  // Timers fire only once the host has activated every component: the player thread waits for
  // this so that in-process consumers listed after the player are active before frame 0.
  node.create_timer(0.05, [this] { all_active_ = true; });
  const SourceStats& st = source_->stats();
  KLOG_INFO(node.name(), "dataset " << path_ << " (" << source_->format() << "): " << st.paired << " pairs, "
                                    << (source_->calibration().rectified ? "rectified" : "raw calibration")
                                    << ", ground truth " << source_->ground_truth().size() << " poses; mode "
                                    << to_string(playback_) << ", qos " << qos
                                    << (lockstep_ ? ", ack on " + ack_topic + " (" + ack_type + ")" : ""));
  update_status();
}

void DatasetPlayerComponent::activate() {
  if (thread_.joinable()) return;
  stop_ = false;
  clock_->reset();
  thread_ = std::thread([this] { run(); });
}

void DatasetPlayerComponent::deactivate() { stop_thread(); }

void DatasetPlayerComponent::shutdown() {
  stop_thread();
  const PlayerSummary s = summary();
  KLOG_INFO(node_ ? node_->name() : "dataset_player",
            "published " << s.published << " frames in " << s.seconds << " s ("
                         << (s.seconds > 0 && s.published > 1 ? (s.published - 1) / s.seconds : 0.0)
                         << " frames/s), ground truth " << s.ground_truth << ", skipped " << s.skipped
                         << ", problems " << s.problems << ", ack timeouts " << s.ack_timeouts);
}

void DatasetPlayerComponent::stop_thread() {
  stop_ = true;
  if (clock_) clock_->cancel();
  if (thread_.joinable()) thread_.join();
}

PlayerSummary DatasetPlayerComponent::summary() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return summary_;
}

bool DatasetPlayerComponent::wait_for_subscribers() {
  while (!stop_ && !all_active_) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  while (!stop_ && frame_pub_->remote_subscribers() + frame_pub_->local_subscribers() < wait_subscribers_)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  return !stop_;
}

// Blocks until frame `seq` may go; false when cancelled.
bool DatasetPlayerComponent::release(int64_t seq, int64_t t_ns) {
  for (;;) {
    const ReleaseResult r = clock_->wait_next(seq, t_ns);
    if (r == ReleaseResult::kReleased) return true;
    if (r == ReleaseResult::kCancelled || stop_) return false;
    // Lockstep timeout: the consumer is slow or gone. Count it, then release anyway.
    int64_t last_seq, last_stamp;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++summary_.ack_timeouts;
      last_seq = last_seq_;
      last_stamp = last_stamp_ns_;
    }
    KLOG_WARN(node_->name(), "no ack for stamp " << last_stamp << " within "
                                                 << playback_.lockstep_timeout_ns * 1e-9 << " s; releasing the next frame");
    clock_->acknowledge(last_seq);
    update_status();
  }
}

void DatasetPlayerComponent::run() {
  if (!wait_for_subscribers()) return;
  int64_t seq = 0;
  int64_t offset_ns = 0;  // loop: later passes are shifted so stamps keep increasing
  uint64_t skipped_before_pass = 0;
  bool error = false;
  std::string error_message;
  for (;;) {
    size_t problems_seen = 0;
    int64_t pass_first = -1, pass_last = -1;
    size_t pass_frames = 0;
    while (!stop_) {
      std::optional<StereoSample> sample;
      {
        rt::ScopedTimer timer(node_->timing("read"));
        sample = source_->next();
      }
      const SourceStats& st = source_->stats();
      {
        std::lock_guard<std::mutex> lock(mutex_);
        summary_.skipped = skipped_before_pass + st.skipped;
      }
      if (st.problems.size() != problems_seen) {
        std::lock_guard<std::mutex> lock(mutex_);
        summary_.problems += st.problems.size() - problems_seen;
        if (summary_.first_problem.empty()) summary_.first_problem = st.problems[problems_seen];
        problems_seen = st.problems.size();
      }
      if (!sample) break;
      const int64_t t_ns = sample->t_ns + offset_ns;
      if (pass_first < 0) pass_first = sample->t_ns;
      pass_last = sample->t_ns;
      ++pass_frames;
      if (!release(seq, t_ns)) break;
      publish(*sample, seq, t_ns);
      ++seq;
      update_status();
    }
    skipped_before_pass += source_->stats().skipped;
    if (stop_) break;
    if (source_->error()) {
      error = true;
      error_message = source_->error()->what();
      KLOG_ERROR(node_->name(), "stopped on a bad frame (on_error: stop): " << error_message);
      break;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++summary_.passes;
    }
    if (!loop_ || pass_frames == 0) break;
    // Next pass one frame period after this pass's last frame.
    const int64_t period = pass_frames > 1 ? (pass_last - pass_first) / static_cast<int64_t>(pass_frames - 1) : 50'000'000;
    offset_ns += pass_last - pass_first + period;
    try {
      source_ = open_stereo_source(path_, options_);
    } catch (const std::exception& e) {
      error = true;
      error_message = e.what();
      KLOG_ERROR(node_->name(), "cannot reopen " << path_ << ": " << error_message);
      break;
    }
    KLOG_INFO(node_->name(), "loop: pass " << summary().passes + 1 << ", stamps shifted by " << offset_ns * 1e-9 << " s");
  }
  const bool cancelled = stop_;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    summary_.finished = !cancelled;
    summary_.error = error;
    summary_.error_message = error_message;
    summary_.late = static_cast<uint64_t>(clock_->stats().late);
  }
  update_status();
  if (cancelled) return;
  const PlayerSummary s = summary();
  KLOG_INFO(node_->name(), "end of dataset: " << s.published << " frames, " << s.skipped << " skipped, " << s.problems
                                              << " problems" << (error ? " (stopped on error)" : ""));
  if (exit_at_end_) node_->request_shutdown(error ? 3 : 0);
}

void DatasetPlayerComponent::publish(const StereoSample& sample, int64_t seq, int64_t t_ns) {
  const StereoCalibration& calib = source_->calibration();
  auto frame = rt::make_message<Frame>();
  rt::fill_stereo_frame(*frame, sample.left, sample.right, calib, t_ns, static_cast<uint64_t>(seq), kCameraFrame);

  std::shared_ptr<Odometry> truth;
  Eigen::Isometry3d T_world_body;
  if (publish_ground_truth_ &&
      pose_at(source_->ground_truth(), static_cast<double>(sample.t_ns) * 1e-9, gt_max_gap_s_, &T_world_body)) {
    truth = rt::make_message<Odometry>();
    rt::fill_header(truth->header, t_ns, "map");
    rt::set_string(truth->child_frame_id, "base_link");
    rt::fill_pose(truth->pose.pose, T_world_body);
  }
  {
    // The ack bookkeeping is set before publishing so a fast consumer's ack is never missed.
    std::lock_guard<std::mutex> lock(mutex_);
    last_stamp_ns_ = t_ns;
    last_seq_ = seq;
  }
  if (truth) gt_pub_->publish(truth);  // first, so a consumer has the truth when the frame arrives
  frame_pub_->publish(frame);
  std::lock_guard<std::mutex> lock(mutex_);
  const int64_t now = rt::Clock::monotonic_ns();
  if (summary_.published == 0) first_publish_ns_ = now;
  ++summary_.published;
  if (truth) ++summary_.ground_truth;
  summary_.seconds = static_cast<double>(now - first_publish_ns_) * 1e-9;
}

void DatasetPlayerComponent::on_ack(int64_t stamp_ns) {
  int64_t seq;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stamp_ns != last_stamp_ns_ || last_seq_ < 0) return;  // stale or foreign stamps
    seq = last_seq_;
  }
  clock_->acknowledge(seq);  // duplicates are ignored by the clock
}

void DatasetPlayerComponent::update_status() {
  const PlayerSummary s = summary();
  const SourceStats& st = source_->stats();
  std::string status = "published " + std::to_string(s.published) + "/" + std::to_string(st.paired) +
                       ", skipped " + std::to_string(s.skipped) + ", problems " +
                       std::to_string(s.problems) + ", ack timeouts " + std::to_string(s.ack_timeouts);
  if (s.finished) status += s.error ? ", stopped on error" : ", finished";
  node_->set_status(status);
}

}  // namespace kestrel::datasets

KESTREL_REGISTER_COMPONENT(kestrel::datasets::DatasetPlayerComponent, "dataset_player",
                           "plays a EuRoC/KITTI folder on /stereo/frame + /dataset/ground_truth (realtime|xN|lockstep|fast)");
