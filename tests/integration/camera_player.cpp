#include "camera_player.h"

#include <gtest/gtest.h>

#include "kestrel/rt/clock.h"
#include "kestrel/rt/convert.h"
#include "kestrel/stereo_sim/trajectory.h"
#include "kestrel/stereo_sim/world.h"
#include "process_util.h"

namespace kestrel::test {

RenderedExcerpt render_excerpt(const std::string& world_name, int count, double start_s, double rate_hz, int width,
                               int height) {
  const sim::World world = sim::World::load(sim::resolve_world_path(world_name));
  const sim::ScriptedTrajectory trajectory(world.trajectory());
  RenderedExcerpt e;
  e.calib = sim::default_sim_calibration(width, height);
  sim::RenderOptions options;
  options.threads = 1;
  sim::StereoRenderer renderer(world, e.calib, options);
  for (int k = 0; k < count; ++k) {
    e.t.push_back(start_s + k / rate_hz);
    e.truth.push_back(trajectory.pose(e.t.back()));
    e.frames.push_back(renderer.render(e.truth.back(), e.t.back()));
  }
  return e;
}

std::shared_ptr<StereoFrameMsg> stereo_frame(const cv::Mat& left, const cv::Mat& right, const StereoCalibration& calib,
                                             int64_t stamp_ns, uint64_t sequence) {
  auto f = rt::make_message<StereoFrameMsg>();
  rt::fill_stereo_frame(*f, left, right, calib, stamp_ns, sequence, "camera_left_optical_frame");
  return f;
}

StatsWatcher::StatsWatcher(rt::Context& context, rt::Strand* strand, std::string type) {
  sub_ = std::make_unique<rt::Subscription<kestrel_msg_dds__ComponentStats_>>(
      context, "rt/kestrel/stats", rt::Qos::state(), strand,
      [this, type = std::move(type)](const rt::MessagePtr<kestrel_msg_dds__ComponentStats_>& m) {
        if (rt::get_string(m->type) != type) return;
        std::lock_guard<std::mutex> lock(mutex_);
        status_ = rt::get_string(m->status);
        for (uint32_t i = 0; i < m->timings._length; ++i)
          median_ms_[rt::get_string(m->timings._buffer[i].name)] = m->timings._buffer[i].median_ms;
      });
}

std::string StatsWatcher::status() {
  std::lock_guard<std::mutex> lock(mutex_);
  return status_;
}

std::map<std::string, double> StatsWatcher::median_ms() {
  std::lock_guard<std::mutex> lock(mutex_);
  return median_ms_;
}

void StatsWatcher::clear_status() {
  std::lock_guard<std::mutex> lock(mutex_);
  status_.clear();
}

void play_lockstep(rt::Publisher<StereoFrameMsg>& publisher, const RenderedExcerpt& excerpt,
                   const std::vector<int64_t>& stamps, int corrupt_at, const std::function<bool(int64_t)>& has_output,
                   StatsWatcher& stats, const std::string& log_path, std::vector<double>* publish_times_s) {
  ASSERT_EQ(stamps.size(), excerpt.frames.size());
  for (size_t k = 0; k < stamps.size(); ++k) {
    const sim::StereoFrame& pair = excerpt.frames[k];
    if (static_cast<int>(k) == corrupt_at) {
      auto bad = stereo_frame(pair.left, pair.right, excerpt.calib, stamps[k] - 50'000'000LL, 1000);
      rt::resize_sequence(bad->left.data, bad->left.data._length / 2);
      publisher.publish(bad);
      ASSERT_TRUE(eventually([&] { return stats.status().find("dropped 1") != std::string::npos; }, 20))
          << "the corrupt frame must be reported in the status; got '" << stats.status() << "'\n"
          << read_file(log_path);
    }
    if (publish_times_s) publish_times_s->push_back(static_cast<double>(rt::Clock::monotonic_ns()) * 1e-9);
    publisher.publish(stereo_frame(pair.left, pair.right, excerpt.calib, stamps[k], k));
    ASSERT_TRUE(eventually([&] { return has_output(stamps[k]); }, 30))
        << "no output for frame " << k << "\n" << read_file(log_path);
  }
}

}  // namespace kestrel::test
