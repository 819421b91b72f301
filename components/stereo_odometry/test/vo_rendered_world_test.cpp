// VO on frames rendered from a shipped world with the motion of the closed-loop mission's vehicle
// (components/mission/src/vehicle.cpp): the yaw rate jumps between +-0.8 rad/s from one frame to the
// next. four_trees' mission lost tracking in exactly this phase and kept the heading error ever after.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "kestrel/stereo_odometry/stereo_odometry.h"
#include "kestrel/stereo_odometry/trajectory_metrics.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/trajectory.h"
#include "kestrel/stereo_sim/world.h"

namespace {

namespace so = kestrel::stereo_odometry;
namespace sim = kestrel::sim;

double yaw_of(const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }

TEST(VoRenderedWorld, YawRateReversalsLikeTheMissionVehicleKeepTracking) {
  const sim::World world = sim::World::load(sim::resolve_world_path("four_trees"));
  const kestrel::StereoCalibration calib = sim::default_sim_calibration(640, 480);
  sim::RenderOptions ro;
  ro.threads = 1;
  sim::StereoRenderer renderer(world, calib, ro);
  so::StereoOdometry vo(calib, so::StereoOdometryOptions{});

  // 10 Hz; yaw rate -0.8 rad/s for 0.5 s, +0.8 rad/s for 1.0 s, -0.8 rad/s for 0.5 s, while creeping
  // forward at 0.3 m/s (the vehicle accelerates slowly at take-off).
  const double dt = 0.1, rate = 0.8;
  Eigen::Vector3d p = world.start();
  double yaw = world.start_yaw();
  const Eigen::Isometry3d T_start = sim::pose_from_xyz_ypr(p, yaw);
  int lost = 0;
  Eigen::Isometry3d T_true = T_start, T_est = Eigen::Isometry3d::Identity();
  for (int k = 0; k <= 20; ++k) {
    T_true = sim::pose_from_xyz_ypr(p, yaw);
    const sim::StereoFrame f = renderer.render(T_true, k * dt);
    const so::OdometryResult r = vo.process(k * dt, f.left, f.right);
    if (r.status != so::TrackingStatus::kOk) {
      ++lost;
      std::printf("frame %d: %s (%s)\n", k, so::to_string(r.status), r.status_reason.c_str());
    }
    T_est = r.T_odom_base;
    const double w = k < 5 ? -rate : (k < 15 ? rate : -rate);
    yaw += w * dt;
    p += 0.3 * dt * Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0.0);
  }
  const Eigen::Isometry3d T_rel = T_start.inverse() * T_true;
  const double yaw_error_deg = std::abs(std::remainder(yaw_of(T_est) - yaw_of(T_rel), 2 * M_PI)) * 180 / M_PI;
  const double position_error = (T_est.translation() - T_rel.translation()).norm();
  std::printf("lost %d, yaw error %.3f deg, position error %.3f m over %.2f m\n", lost, yaw_error_deg,
              position_error, T_rel.translation().norm());
  EXPECT_EQ(lost, 0);
  EXPECT_LT(yaw_error_deg, 1.0);
  EXPECT_LT(position_error, 0.05);
}

// A real-time loop_course flight lost one frame at the onset of a 1 rad/s turn (the frame came
// 0.15 s after the one before). The thesis' reset holds the pose over the loss, so the turn made
// meanwhile was never measured: the heading stayed 8.9 deg off and the vehicle missed its next
// via point by 2.4 m. Here: 20 Hz, a turn at 1 rad/s while flying at 1 m/s, and one covered
// frame a quarter of the way in. Returns the yaw error (deg) at the end.
double yaw_error_after_a_covered_frame(const so::StereoOdometryOptions& options, int* lost, int* recovered) {
  const sim::World world = sim::World::load(sim::resolve_world_path("four_trees"));
  const kestrel::StereoCalibration calib = sim::default_sim_calibration(640, 480);
  sim::RenderOptions ro;
  ro.threads = 1;
  sim::StereoRenderer renderer(world, calib, ro);
  so::StereoOdometry vo(calib, options);
  const double dt = 0.05, rate = 1.0;
  Eigen::Vector3d p = world.start();
  double yaw = world.start_yaw();
  const Eigen::Isometry3d T_start = sim::pose_from_xyz_ypr(p, yaw);
  Eigen::Isometry3d T_true = T_start, T_est = Eigen::Isometry3d::Identity();
  *lost = *recovered = 0;
  for (int k = 0; k <= 24; ++k) {
    T_true = sim::pose_from_xyz_ypr(p, yaw);
    sim::StereoFrame f = renderer.render(T_true, k * dt);
    if (k == 6) {  // lens covered for one frame
      f.left.setTo(cv::Scalar::all(128));
      f.right.setTo(cv::Scalar::all(128));
    }
    const so::OdometryResult r = vo.process(k * dt, f.left, f.right);
    *lost += r.status == so::TrackingStatus::kLost;
    *recovered += r.recovered;
    T_est = r.T_odom_base;
    if (k >= 5) yaw += rate * dt;
    p += 1.0 * dt * Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0.0);
  }
  const Eigen::Isometry3d T_rel = T_start.inverse() * T_true;
  return std::abs(std::remainder(yaw_of(T_est) - yaw_of(T_rel), 2 * M_PI)) * 180 / M_PI;
}

TEST(VoRenderedWorld, AFrameLostInATurnKeepsTheHeading) {
  so::StereoOdometryOptions reset_only;
  reset_only.recovery_max_gap_s = 0;
  int lost = 0, recovered = 0;
  const double reset_deg = yaw_error_after_a_covered_frame(reset_only, &lost, &recovered);
  std::printf("reset only: lost %d, yaw error %.3f deg\n", lost, reset_deg);
  EXPECT_EQ(recovered, 0);
  // 2 frames lost, the turn between the last good frame and the second of them not measured.
  EXPECT_GT(reset_deg, 4.0);
  const double recovery_deg = yaw_error_after_a_covered_frame(so::StereoOdometryOptions{}, &lost, &recovered);
  std::printf("recovery: lost %d, recovered %d, yaw error %.3f deg\n", lost, recovered, recovery_deg);
  EXPECT_EQ(lost, 1);
  EXPECT_EQ(recovered, 1);
  EXPECT_LT(recovery_deg, 1.0);
}

// The real-time mission renders at 320x240 (fx = 210). With the detector threshold and the pixel
// windows tuned at 640x480, the VO found ~180 instead of 800 features per image there and drifted
// 5x more on experiment1 (1.4 % vs 0.28 % over 5 m segments; the lockstep mission failed with
// ATE 3.3 m). Rendered here: experiment1's whole 69 s (84 m) VO trajectory at 320x240; issue 5's
// bound for rendered sequences is < 1 % of the distance travelled.
double relative_error_at_320x240(const so::StereoOdometryOptions& options, double* median_percent) {
  const sim::World world = sim::World::load(sim::resolve_world_path("experiment1"));
  const kestrel::StereoCalibration calib = sim::default_sim_calibration(320, 240);
  sim::RenderOptions ro;
  ro.threads = 1;
  sim::StereoRenderer renderer(world, calib, ro);
  so::StereoOdometry vo(calib, options);
  const sim::ScriptedTrajectory traj(sim::load_trajectory_file("config/trajectories/vo_experiment1.yaml"));
  const kestrel::Trajectory gt = traj.sample(10.0);
  kestrel::Trajectory est;
  int lost = 0;
  for (const auto& g : gt) {
    const sim::StereoFrame f = renderer.render(g.T_world_body, g.t);
    const so::OdometryResult r = vo.process(g.t, f.left, f.right);
    lost += r.status != so::TrackingStatus::kOk;
    est.push_back({g.t, r.T_odom_base});
  }
  EXPECT_EQ(lost, 0);
  const so::RelativeErrorResult rel = so::relative_translation_error(est, gt, 5.0);
  EXPECT_GT(rel.segments, 600u);
  *median_percent = rel.median_percent;
  return rel.mean_percent;
}

TEST(VoRenderedWorld, Experiment1At320x240DriftsLessThanOnePercent) {
  double median = 0;
  so::StereoOdometryOptions options;
  if (const char* old = std::getenv("KESTREL_VO_UNSCALED"); old && *old == '1') {
    options.reference_focal_px = 0;  // the 640x480-tuned pixel sizes, to show this test fails with them
    options.target_detections = 0;
  }
  const double mean = relative_error_at_320x240(options, &median);
  std::printf("320x240 experiment1: RTE over 5 m mean %.3f %%, median %.3f %%\n", mean, median);
  EXPECT_LT(mean, 1.0);
  EXPECT_LT(median, 1.0);
}

}  // namespace
