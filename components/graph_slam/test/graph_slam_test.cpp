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


// max_node_features keeps the strongest features by detector response, with their 3D points,
// in the keyframe's order; a keyframe at or under the cap is kept whole.
TEST(GraphSlam, NodeKeepsItsStrongestFeatures) {
  SyntheticWorldOptions w;
  w.laps = 0.1;
  const SyntheticSequence seq = make_synthetic_sequence(w);
  Keyframe kf = seq.keyframes.at(0);
  ASSERT_GT(kf.keypoints.size(), 40u);
  std::mt19937 rng(5);
  std::vector<float> responses(kf.keypoints.size());
  for (size_t i = 0; i < responses.size(); ++i) responses[i] = static_cast<float>(i);
  std::shuffle(responses.begin(), responses.end(), rng);
  for (size_t i = 0; i < responses.size(); ++i) kf.keypoints[i].response = responses[i];
  const size_t cap = 25;
  const float cut = static_cast<float>(responses.size() - cap);  // responses >= cut are the strongest
  GraphSlamOptions o = options_for(w);
  o.max_node_features = cap;
  GraphSlam slam(o);
  slam.process(kf);
  const Node& node = slam.node(0);
  ASSERT_EQ(node.keypoints.size(), cap);
  ASSERT_EQ(node.points_camera.size(), cap);
  size_t k = 0;
  for (size_t i = 0; i < kf.keypoints.size(); ++i) {
    if (kf.keypoints[i].response < cut) continue;
    ASSERT_LT(k, cap);
    EXPECT_EQ(node.keypoints[k], kf.keypoints[i].pt) << "feature " << i;
    EXPECT_EQ(node.points_camera[k], kf.points_camera[i]) << "feature " << i;
    ++k;
  }
  EXPECT_EQ(k, cap);
  Keyframe next = seq.keyframes.at(1);
  next.keypoints.resize(cap);
  next.points_camera.resize(cap);
  next.descriptors = next.descriptors.rowRange(0, static_cast<int>(cap)).clone();
  slam.process(next);
  EXPECT_EQ(slam.node(1).keypoints.size(), cap);
}
