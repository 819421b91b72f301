#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "kestrel/common/error.h"
#include "kestrel/graph_slam/graph_slam.h"
#include "kestrel/graph_slam/synthetic.h"
#include "slam_test_util.h"

using namespace kestrel;
using namespace kestrel::graph_slam;

using namespace kestrel::graph_slam::testing;

TEST(GraphSlam, TwoLapsLoopClosuresHalveTheError) {
  SyntheticWorldOptions w;
  w.laps = 2.2;
  w.keyframes_per_lap = 100;
  w.max_features = 200;
  const SyntheticSequence seq = make_synthetic_sequence(w);
  GraphSlam slam(options_for(w));
  std::vector<Eigen::Isometry3d> odom;
  for (const auto& kf : seq.keyframes) {
    slam.process(kf);
    odom.push_back(kf.T_odom_base);
  }
  slam.optimize();
  size_t accepted = 0, correct = 0;
  for (const auto& e : slam.loop_events()) {
    if (!e.accepted) continue;
    ++accepted;
    // A loop is correct when its measured relative pose agrees with the ground truth.
    const Eigen::Isometry3d truth =
        seq.ground_truth[e.candidate_node].T_world_body.inverse() * seq.ground_truth[e.query_node].T_world_body;
    correct += (truth.translation() - e.T_candidate_query.translation()).norm() < 0.5;
  }
  const double vo = rmse_vs_truth(odom, seq.ground_truth);
  const double slam_err = rmse_vs_truth(slam.poses(), seq.ground_truth);
  EXPECT_GE(accepted, 10u);
  EXPECT_EQ(correct, accepted);  // precision 100 %
  EXPECT_LE(slam_err, 0.5 * vo) << "VO " << vo << " SLAM " << slam_err;
  const Eigen::Isometry3d correction = slam.T_map_odom();
  EXPECT_TRUE(correction.matrix().allFinite());
}

