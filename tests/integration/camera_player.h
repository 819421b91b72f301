// The camera side of a component integration test: renders an excerpt of a world's scripted
// trajectory once (before the component runs, so the renderer does not disturb its timings),
// publishes the pairs in lockstep with the component's output, and follows the component's
// `kestrel/stats` status line.
#pragma once

#include <Eigen/Geometry>

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "kestrel/common/stereo_calibration.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/msgs.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/strand.h"
#include "kestrel/rt/subscription.h"
#include "kestrel/stereo_sim/renderer.h"

namespace kestrel::test {

using StereoFrameMsg = kestrel_msg_dds__StereoFrame_;

/// `count` pairs at `rate_hz` from `start_s` into the world's trajectory; truth[k] is the
/// rendered base pose in the world frame (REP-103), t[k] its trajectory time (s).
struct RenderedExcerpt {
  StereoCalibration calib;
  std::vector<double> t;
  std::vector<Eigen::Isometry3d> truth;
  std::vector<sim::StereoFrame> frames;
};
RenderedExcerpt render_excerpt(const std::string& world, int count, double start_s, double rate_hz, int width = 320,
                               int height = 240);

/// A StereoFrame message of one pair (left optical frame, both camera infos from `calib`).
std::shared_ptr<StereoFrameMsg> stereo_frame(const cv::Mat& left, const cv::Mat& right, const StereoCalibration& calib,
                                             int64_t stamp_ns, uint64_t sequence);

/// Follows the ComponentStats of every component of one `type`: the last status line and the
/// last median per stage (ms).
class StatsWatcher {
 public:
  StatsWatcher(rt::Context& context, rt::Strand* strand, std::string type);
  std::string status();
  std::map<std::string, double> median_ms();
  /// Forgets the status, so a restarted component's own first report can be awaited.
  void clear_status();

 private:
  std::mutex mutex_;
  std::string status_;
  std::map<std::string, double> median_ms_;
  std::unique_ptr<rt::Subscription<kestrel_msg_dds__ComponentStats_>> sub_;
};

/// Lockstep playback: publishes frames[k] stamped stamps[k] and waits (30 s at most) until
/// `has_output(stamps[k])`. Just before frame `corrupt_at` it publishes a pair whose left image
/// data is shorter than step * height (sequence 1000, stamped 50 ms earlier) and waits for the
/// component to report "dropped 1". Fatal gtest failures name the frame and append the log.
/// `publish_times_s` (optional) receives the monotonic time (s) each good frame was published.
void play_lockstep(rt::Publisher<StereoFrameMsg>& publisher, const RenderedExcerpt& excerpt,
                   const std::vector<int64_t>& stamps, int corrupt_at, const std::function<bool(int64_t)>& has_output,
                   StatsWatcher& stats, const std::string& log_path, std::vector<double>* publish_times_s = nullptr);

}  // namespace kestrel::test
