// Rendered loop closure precision: the first 15 s of the loop_course SLAM trajectory
// (config/trajectories/slam_loop_course.yaml) along the block's first facade. The world's wall
// textures are periodic tiles, so a keyframe looks like one a few metres back and PnP verifies
// the shifted match (measured on the full run: 129 such loops passed PnP). The real pipeline
// runs here: Embree renderer -> stereo VO -> GraphSlam, and every loop edge that enters the
// graph is checked against the rendered ground truth.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "../src/vo_keyframe.h"
#include "kestrel/graph_slam/graph_slam.h"
#include "kestrel/stereo_odometry/stereo_odometry.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/trajectory.h"
#include "kestrel/stereo_sim/world.h"

using namespace kestrel;
using namespace kestrel::graph_slam;

namespace {

struct RenderedKeyframes {
  StereoCalibration calib;
  std::vector<Keyframe> keyframes;
  std::vector<Eigen::Isometry3d> truth;  // T_world_base at each keyframe
};

RenderedKeyframes render_and_track(const std::string& world_name, const std::string& trajectory_file,
                                   double duration_s, double rate_hz) {
  const sim::World world = sim::World::load(sim::resolve_world_path(world_name));
  const sim::ScriptedTrajectory trajectory(sim::load_trajectory_file(trajectory_file));
  RenderedKeyframes out;
  out.calib = sim::default_sim_calibration(640, 480);  // what `kestrel sim sequence` renders by default
  sim::RenderOptions ro;
  ro.threads = 1;
  sim::StereoRenderer renderer(world, out.calib, ro);
  stereo_odometry::StereoOdometry vo(out.calib);
  KeyframeCovariance since_keyframe;
  for (const StampedPose& p : trajectory.sample(rate_hz, duration_s)) {
    const sim::StereoFrame f = renderer.render(p.T_world_body, p.t);
    const auto r = vo.process(p.t, f.left, f.right);
    since_keyframe.add(r);
    if (!r.is_keyframe) continue;
    out.keyframes.push_back(to_slam_keyframe(vo.last_keyframe(), since_keyframe.take(), r));
    out.truth.push_back(trajectory.pose(vo.last_keyframe().t));
  }
  return out;
}

struct Precision {
  size_t entered = 0, false_entered = 0;
  LoopCounts counts;
  std::string false_list;
};

Precision run_slam(const RenderedKeyframes& seq, bool gate) {
  GraphSlamOptions o;
  o.camera = {seq.calib.fx, seq.calib.fy, seq.calib.cx, seq.calib.cy};
  o.T_base_camera = stereo_odometry::default_T_base_camera();
  o.consistency.enabled = gate;
  GraphSlam slam(o);
  for (const auto& kf : seq.keyframes) slam.process(kf);
  Precision p;
  p.counts = slam.loop_counts();
  std::ostringstream list;
  for (const auto& e : slam.loop_events()) {
    if (e.outcome != LoopOutcome::kAccepted && e.outcome != LoopOutcome::kSwitchedOff) continue;
    ++p.entered;
    const Eigen::Isometry3d truth = seq.truth[e.candidate_node].inverse() * seq.truth[e.query_node];
    const Eigen::Isometry3d err = truth.inverse() * e.T_candidate_query;
    const double et = err.translation().norm();
    const double er = Eigen::AngleAxisd(err.linear()).angle() * 180.0 / M_PI;
    // Same limits as `kestrel slam run` (--loop-max-error-m 0.5, --loop-max-error-deg 5).
    if (et > 0.5 || er > 5.0) {
      ++p.false_entered;
      list << " " << e.candidate_node << "->" << e.query_node << " (" << et << " m, " << er << " deg)";
    }
  }
  p.false_list = list.str();
  return p;
}

}  // namespace

TEST(GraphSlamRendered, NoFalseLoopEdgeOnTheRepeatingFacadesOfLoopCourse) {
  const RenderedKeyframes seq =
      render_and_track("loop_course", "config/trajectories/slam_loop_course.yaml", /*duration_s=*/15.0, 10.0);
  ASSERT_GE(seq.keyframes.size(), 40u);
  const Precision gated = run_slam(seq, true);
  EXPECT_EQ(gated.false_entered, 0u) << "false loop edges entered the graph:" << gated.false_list;
  EXPECT_GT(gated.counts.rejected_by_consistency, 0u);
  // Without the gate the same keyframes let wrong-tile loops into the graph: the excerpt does
  // contain the hazard the gate is for (otherwise the check above would prove nothing).
  const Precision ungated = run_slam(seq, false);
  EXPECT_GT(ungated.false_entered, 0u);
  std::printf("keyframes %zu; gate on: %zu hypotheses, %zu rejected by geometry, %zu by consistency, %zu entered "
              "(%zu false); gate off: %zu entered (%zu false)\n",
              seq.keyframes.size(), gated.counts.hypotheses, gated.counts.rejected_by_geometry,
              gated.counts.rejected_by_consistency, gated.entered, gated.false_entered, ungated.entered,
              ungated.false_entered);
}
