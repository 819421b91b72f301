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
  const SyntheticWorldOptions w = short_lap_world();
  SyntheticSequence seq = make_synthetic_sequence(w);
  std::mt19937 rng(9);
  const size_t n = seq.keyframes.size();
  append_repeated_scenes(seq, 40, &rng);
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

