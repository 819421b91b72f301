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

TEST(GraphSlam, RepeatedSignaturesWithoutGeometryAreRejected) {
  // "Four identical trees": later images repeat earlier descriptors exactly, but the 3D layout
  // is shuffled, so no rigid motion explains the matches.
  SyntheticWorldOptions w;
  w.laps = 0.8;
  w.keyframes_per_lap = 100;
  w.max_features = 200;
  SyntheticSequence seq = make_synthetic_sequence(w);
  std::mt19937 rng(9);
  const size_t n = seq.keyframes.size();
  for (int k = 0; k < 40; ++k) {
    Keyframe copy = seq.keyframes[10 + (k % 4)];  // four identical "trees", over and over
    Keyframe& last = seq.keyframes.back();
    copy.id = static_cast<int64_t>(n + k);
    copy.stamp = last.stamp + 0.5;
    copy.T_odom_base = last.T_odom_base;
    copy.T_odom_base.translation().x() += 0.5;
    std::shuffle(copy.points_camera.begin(), copy.points_camera.end(), rng);
    seq.keyframes.push_back(copy);
  }
  GraphSlam slam(options_for(w));
  for (const auto& kf : seq.keyframes) slam.process(kf);
  size_t hypotheses = 0;
  for (const auto& e : slam.loop_events()) {
    if (e.query_node >= static_cast<int>(n)) {
      ++hypotheses;
      EXPECT_FALSE(e.accepted) << e.query_node << " -> " << e.candidate_node;
      EXPECT_FALSE(e.reason.empty());
    }
  }
  EXPECT_GT(hypotheses, 0u);  // the appearance filter did fire: geometry had to reject it
}

