// Stereo depth on rendered pairs of every shipped world against the renderer's exact depth:
// Kestrel's default SGM → Z = fx·B/d, compared with ground truth for pixels within 7 m.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "kestrel/stereo_depth/disparity.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/trajectory.h"
#include "kestrel/stereo_sim/world.h"

namespace {

constexpr double kMaxRangeM = 7.0;

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

struct DepthScore {
  double median_rel_error = 0;
  double p90_rel_error = 0;
  double density = 0;  // fraction of GT pixels within range that got a disparity
  size_t pixels = 0;
};

DepthScore score_world(const std::string& world_path) {
  namespace sim = kestrel::sim;
  const sim::World world = sim::World::load(world_path);
  const auto calib = sim::default_sim_calibration();
  sim::RenderOptions ro;
  ro.threads = 2;
  ro.max_range = 60.0;  // as the missions: the far ground is sky, not aliased texture
  sim::StereoRenderer renderer(world, calib, ro);
  kestrel::stereo::DisparityOptions dopt;  // the default matcher: SGM, census
  dopt.max_disparity = 96;                 // fx·B = 96.6 px: everything beyond 1 m
  const kestrel::stereo::DisparityMatcher matcher(dopt);
  const sim::ScriptedTrajectory trajectory(world.trajectory());
  std::vector<double> errors;
  size_t in_range = 0;
  constexpr int kPoses = 4;
  for (int k = 0; k < kPoses; ++k) {
    const double t = trajectory.duration() * (k + 0.5) / kPoses;
    const sim::StereoFrame frame = renderer.render(trajectory.pose(t), t);
    const cv::Mat disparity = matcher.compute(frame.left, frame.right);
    for (int v = 0; v < frame.depth.rows; ++v)
      for (int u = 0; u < frame.depth.cols; ++u) {
        const float z_gt = frame.depth.at<float>(v, u);
        if (!(z_gt > 0.0f) || z_gt > kMaxRangeM) continue;
        ++in_range;
        const float d = disparity.at<float>(v, u);
        if (!(d > 0.0f)) continue;
        const double z = calib.fx * calib.baseline_m / d;
        if (z > kMaxRangeM) continue;  // the cloud's range limit drops it anyway
        errors.push_back(std::fabs(z - z_gt) / z_gt);
      }
  }
  DepthScore s;
  s.pixels = errors.size();
  if (errors.empty()) return s;
  s.median_rel_error = median(errors);
  std::nth_element(errors.begin(), errors.begin() + errors.size() * 9 / 10, errors.end());
  s.p90_rel_error = errors[errors.size() * 9 / 10];
  s.density = in_range ? static_cast<double>(s.pixels) / in_range : 0.0;
  return s;
}

class SimDepthAccuracy : public ::testing::TestWithParam<std::string> {};

TEST_P(SimDepthAccuracy, MedianDepthErrorBelowOnePercentWithinSevenMetres) {
  const DepthScore s = score_world("config/worlds/" + GetParam() + ".yaml");
  std::printf("[ depth ] %-14s pixels %8zu  density %.3f  median rel. error %.4f %%  p90 %.3f %%\n",
              GetParam().c_str(), s.pixels, s.density, 100 * s.median_rel_error, 100 * s.p90_rel_error);
  ASSERT_GT(s.pixels, 10000u) << "too few matched pixels within 7 m to judge";
  EXPECT_LT(s.median_rel_error, 0.01);
}

INSTANTIATE_TEST_SUITE_P(ShippedWorlds, SimDepthAccuracy,
                         ::testing::Values("experiment1", "experiment2", "four_trees", "iron_tank", "loop_course",
                                           "moving_people", "urban_canyon"));

}  // namespace
