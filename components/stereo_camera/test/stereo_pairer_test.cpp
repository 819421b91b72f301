// StereoPairer property tests on synthetic time-stamp streams: jitter, drops, reordering,
// clock offset, late frames, a dead camera. Frame identity travels in `sequence`, so every
// pair can be checked against the truth.
#include "kestrel/stereo_camera/stereo_pairer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>

namespace kestrel::stereo_camera {
namespace {

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kPeriod = 33'333'333;  // 30 fps

struct StreamSpec {
  int frames = 300;
  int64_t jitter_ns = 0;       // uniform +- per stamp
  double drop_left = 0, drop_right = 0;
  int64_t right_offset_ns = 0;  // right clock = left clock + offset
  int64_t max_latency_ns = 0;   // arrival = stamp + U(0, latency): reorders within a stream when > period
  uint32_t seed = 1;
};

struct Event {
  int64_t arrival;
  bool left;
  TimedFrame frame;
};

struct Synthetic {
  std::vector<Event> events;  // in arrival order
  std::set<int64_t> left_ids, right_ids, both;
};

Synthetic make_streams(const StreamSpec& s) {
  std::mt19937 rng(s.seed);
  std::uniform_int_distribution<int64_t> jitter(-s.jitter_ns, s.jitter_ns);
  std::uniform_int_distribution<int64_t> latency(0, s.max_latency_ns);
  std::uniform_real_distribution<double> u(0, 1);
  Synthetic out;
  const int64_t t0 = 1'000'000'000'000;
  for (int k = 0; k < s.frames; ++k) {
    const int64_t t = t0 + k * kPeriod;
    if (u(rng) >= s.drop_left) {
      const int64_t stamp = t + jitter(rng);
      out.events.push_back({stamp + latency(rng), true, TimedFrame{stamp, cv::Mat(), k}});
      out.left_ids.insert(k);
    }
    if (u(rng) >= s.drop_right) {
      const int64_t stamp = t + s.right_offset_ns + jitter(rng);
      out.events.push_back({stamp - s.right_offset_ns + latency(rng), false, TimedFrame{stamp, cv::Mat(), k}});
      out.right_ids.insert(k);
    }
  }
  std::stable_sort(out.events.begin(), out.events.end(),
                   [](const Event& a, const Event& b) { return a.arrival < b.arrival; });
  for (int64_t id : out.left_ids)
    if (out.right_ids.count(id)) out.both.insert(id);
  return out;
}

std::vector<PairedFrames> run(StereoPairer* pairer, const Synthetic& syn) {
  std::vector<PairedFrames> pairs;
  for (const Event& e : syn.events) {
    if (e.left) pairer->push_left(e.frame);
    else pairer->push_right(e.frame);
    while (auto p = pairer->pop()) pairs.push_back(*p);
  }
  pairer->flush();
  while (auto p = pairer->pop()) pairs.push_back(*p);
  return pairs;
}

// The invariants every run must satisfy.
void expect_correct(const std::vector<PairedFrames>& pairs, const Synthetic& syn, const StereoPairer& pairer,
                    bool expect_all_pairs = true) {
  const PairerStats& st = pairer.stats();
  std::set<int64_t> used_left, used_right;
  int64_t last_t = std::numeric_limits<int64_t>::min();
  for (const auto& p : pairs) {
    EXPECT_EQ(p.left.sequence, p.right.sequence) << "wrong partner at t=" << p.t_ns;
    EXPECT_LE(std::llabs(p.dt_ns), pairer.options().tolerance_ns);
    EXPECT_TRUE(used_left.insert(p.left.sequence).second) << "left frame used twice";
    EXPECT_TRUE(used_right.insert(p.right.sequence).second) << "right frame used twice";
    EXPECT_GE(p.t_ns, last_t) << "pairs out of order";
    last_t = p.t_ns;
  }
  EXPECT_EQ(st.pushed_left, syn.left_ids.size());
  EXPECT_EQ(st.pushed_right, syn.right_ids.size());
  EXPECT_EQ(st.paired, pairs.size());
  EXPECT_EQ(st.paired + st.dropped_left, st.pushed_left);
  EXPECT_EQ(st.paired + st.dropped_right, st.pushed_right);
  if (expect_all_pairs) {
    EXPECT_EQ(pairs.size(), syn.both.size());
    EXPECT_EQ(st.dropped_late, 0u);
    EXPECT_EQ(st.dropped_overflow, 0u);
  }
}

TEST(StereoPairer, IdenticalStampsPairImmediately) {
  StereoPairer pairer;
  for (int k = 0; k < 50; ++k) {
    const int64_t t = 5'000 * kMs + k * kPeriod;
    pairer.push_left({t, cv::Mat(), k});
    EXPECT_FALSE(pairer.pop());
    pairer.push_right({t, cv::Mat(), k});
    auto p = pairer.pop();
    ASSERT_TRUE(p) << "triggered pair " << k << " must not wait for the next frame";
    EXPECT_EQ(p->left.sequence, k);
    EXPECT_EQ(p->dt_ns, 0);
  }
  EXPECT_EQ(pairer.stats().paired, 50u);
  EXPECT_EQ(pairer.stats().max_abs_dt_ns, 0);
}

TEST(StereoPairer, JitterAndDropsOverManySeeds) {
  for (uint32_t seed = 1; seed <= 25; ++seed) {
    StreamSpec spec;
    spec.seed = seed;
    spec.jitter_ns = 1'500'000;
    spec.drop_left = 0.1;
    spec.drop_right = 0.15;
    StereoPairerOptions o;
    o.tolerance_ns = 4 * kMs;
    StereoPairer pairer(o);
    const Synthetic syn = make_streams(spec);
    const auto pairs = run(&pairer, syn);
    SCOPED_TRACE(seed);
    expect_correct(pairs, syn, pairer);
    EXPECT_EQ(pairer.stats().dropped_left, syn.left_ids.size() - syn.both.size());
    EXPECT_LE(pairer.stats().max_abs_dt_ns, 2 * spec.jitter_ns);
  }
}

TEST(StereoPairer, ReorderedArrivalsWithinTheWindow) {
  for (uint32_t seed = 1; seed <= 15; ++seed) {
    StreamSpec spec;
    spec.seed = seed;
    spec.jitter_ns = 1 * kMs;
    spec.drop_left = spec.drop_right = 0.05;
    spec.max_latency_ns = 80 * kMs;  // > 2 periods: frames overtake each other
    StereoPairerOptions o;
    o.tolerance_ns = 4 * kMs;
    o.reorder_window_ns = 90 * kMs;
    StereoPairer pairer(o);
    const Synthetic syn = make_streams(spec);
    // The stream really is reordered.
    int inversions = 0;
    int64_t last = 0;
    for (const auto& e : syn.events)
      if (e.left) {
        if (e.frame.t_ns < last) ++inversions;
        last = std::max(last, e.frame.t_ns);
      }
    ASSERT_GT(inversions, 0);
    const auto pairs = run(&pairer, syn);
    SCOPED_TRACE(seed);
    expect_correct(pairs, syn, pairer);
  }
}

TEST(StereoPairer, ReorderingBeyondTheWindowIsCountedAsLate) {
  StreamSpec spec;
  spec.max_latency_ns = 200 * kMs;
  spec.seed = 3;
  StereoPairerOptions o;
  o.tolerance_ns = 4 * kMs;
  o.reorder_window_ns = 0;
  StereoPairer pairer(o);
  const Synthetic syn = make_streams(spec);
  const auto pairs = run(&pairer, syn);
  expect_correct(pairs, syn, pairer, false);  // pairs that are made are still right
  EXPECT_GT(pairer.stats().dropped_late, 0u);
  EXPECT_LT(pairs.size(), syn.both.size());
}

TEST(StereoPairer, ClockOffsetBreaksPairingUnlessCorrected) {
  StreamSpec spec;
  spec.jitter_ns = 1 * kMs;
  spec.right_offset_ns = 12 * kMs;
  spec.drop_left = spec.drop_right = 0.05;
  const Synthetic syn = make_streams(spec);
  StereoPairerOptions o;
  o.tolerance_ns = 4 * kMs;
  {
    StereoPairer uncorrected(o);
    const auto pairs = run(&uncorrected, syn);
    EXPECT_TRUE(pairs.empty());
    EXPECT_EQ(uncorrected.stats().dropped_left, syn.left_ids.size());
    EXPECT_EQ(uncorrected.stats().dropped_right, syn.right_ids.size());
  }
  {
    StereoPairerOptions known = o;
    known.right_offset_ns = -12 * kMs;  // left clock = right clock - 12 ms
    StereoPairer pairer(known);
    const auto pairs = run(&pairer, syn);
    expect_correct(pairs, syn, pairer);
  }
  {
    StereoPairerOptions estimated = o;
    estimated.estimate_offset = true;
    StereoPairer pairer(estimated);
    const auto pairs = run(&pairer, syn);
    expect_correct(pairs, syn, pairer);
    EXPECT_TRUE(pairer.stats().offset_estimated);
    EXPECT_NEAR(static_cast<double>(pairer.stats().offset_ns), -12.0 * kMs, 2.0 * kMs);
  }
}

TEST(StereoPairer, DeadRightCameraCannotGrowMemory) {
  StereoPairerOptions o;
  o.max_buffered = 8;
  StereoPairer pairer(o);
  for (int k = 0; k < 100; ++k) pairer.push_left({k * kPeriod, cv::Mat(), k});
  EXPECT_FALSE(pairer.pop());
  EXPECT_EQ(pairer.stats().dropped_overflow, 92u);
  pairer.flush();
  EXPECT_EQ(pairer.stats().dropped_left, 100u);
  EXPECT_EQ(pairer.stats().paired, 0u);
}

TEST(StereoPairer, NearestWinsWhenTwoCandidatesFitTheTolerance) {
  StereoPairerOptions o;
  o.tolerance_ns = 10 * kMs;
  StereoPairer pairer(o);
  pairer.push_right({100 * kMs, cv::Mat(), 1});
  pairer.push_right({106 * kMs, cv::Mat(), 2});
  pairer.push_left({104 * kMs, cv::Mat(), 2});
  pairer.flush();
  auto p = pairer.pop();
  ASSERT_TRUE(p);
  EXPECT_EQ(p->right.sequence, 2);
  EXPECT_EQ(p->dt_ns, -2 * kMs);
  EXPECT_FALSE(pairer.pop());
  EXPECT_EQ(pairer.stats().dropped_right, 1u);
}

TEST(StereoPairer, EarliestFrameTakesItsNearestOfTwoCandidates) {
  StereoPairerOptions o;
  o.tolerance_ns = 10 * kMs;
  StereoPairer pairer(o);
  pairer.push_left({100 * kMs, cv::Mat(), 1});
  pairer.push_right({107 * kMs, cv::Mat(), 2});
  pairer.push_right({102 * kMs, cv::Mat(), 1});
  pairer.flush();
  auto p = pairer.pop();
  ASSERT_TRUE(p);
  EXPECT_EQ(p->right.sequence, 1);
  EXPECT_EQ(pairer.stats().dropped_right, 1u);
}

TEST(StereoPairer, RejectsInvalidOptions) {
  StereoPairerOptions o;
  o.tolerance_ns = -1;
  EXPECT_THROW(StereoPairer{o}, std::invalid_argument);
}

}  // namespace
}  // namespace kestrel::stereo_camera
