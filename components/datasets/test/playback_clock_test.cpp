// PlaybackClock with a fake clock: release times per mode, lockstep handshake, cancel.
#include "kestrel/datasets/playback_clock.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

namespace kestrel::datasets {
namespace {

constexpr int64_t kMs = 1'000'000;

std::vector<int64_t> release_times(PlaybackOptions o, const std::vector<int64_t>& stamps, FakeClock* clock) {
  PlaybackClock playback(o, clock);
  std::vector<int64_t> out;
  for (size_t i = 0; i < stamps.size(); ++i) {
    EXPECT_EQ(playback.wait_next(static_cast<int64_t>(i), stamps[i]), ReleaseResult::kReleased);
    out.push_back(clock->now_ns());
  }
  return out;
}

const std::vector<int64_t> kStamps = {5000 * kMs, 5050 * kMs, 5100 * kMs, 5100 * kMs, 5333 * kMs};

TEST(PlaybackClock, RealtimeReleasesAtDataTimeOffsets) {
  FakeClock clock(1'000 * kMs);
  const auto t = release_times(parse_playback_mode("realtime"), kStamps, &clock);
  for (size_t i = 0; i < t.size(); ++i) EXPECT_EQ(t[i] - 1'000 * kMs, kStamps[i] - kStamps[0]) << i;
}

TEST(PlaybackClock, RateScalesTheSchedule) {
  for (double rate : {2.0, 0.5, 10.0}) {
    FakeClock clock(0);
    PlaybackOptions o;
    o.mode = PlaybackMode::kRate;
    o.rate = rate;
    const auto t = release_times(o, kStamps, &clock);
    for (size_t i = 0; i < t.size(); ++i)
      EXPECT_NEAR(static_cast<double>(t[i]), (kStamps[i] - kStamps[0]) / rate, 1.0) << "rate " << rate;
  }
}

TEST(PlaybackClock, AsFastAsPossibleNeverWaits) {
  FakeClock clock(77);
  const auto t = release_times(parse_playback_mode("as_fast_as_possible"), kStamps, &clock);
  for (int64_t v : t) EXPECT_EQ(v, 77);
}

TEST(PlaybackClock, LateFramesAreReleasedAtOnceAndCounted) {
  FakeClock clock(0);
  PlaybackClock playback(parse_playback_mode("realtime"), &clock);
  ASSERT_EQ(playback.wait_next(0, 0), ReleaseResult::kReleased);
  clock.advance(300 * kMs);  // the consumer was slow
  ASSERT_EQ(playback.wait_next(1, 50 * kMs), ReleaseResult::kReleased);
  EXPECT_EQ(clock.now_ns(), 300 * kMs);
  ASSERT_EQ(playback.wait_next(2, 400 * kMs), ReleaseResult::kReleased);
  EXPECT_EQ(clock.now_ns(), 400 * kMs);  // back on schedule
  EXPECT_EQ(playback.stats().late, 1);
  EXPECT_EQ(playback.stats().max_lateness_ns, 250 * kMs);
  EXPECT_THROW(playback.wait_next(3, 100 * kMs), std::invalid_argument);  // time went backwards
}

TEST(PlaybackClock, LockstepWaitsForTheAcknowledgement) {
  FakeClock clock(0);
  PlaybackClock playback(parse_playback_mode("lockstep"), &clock);
  EXPECT_EQ(playback.wait_next(0, 0), ReleaseResult::kReleased);
  EXPECT_EQ(playback.wait_next(1, 50 * kMs, 10 * kMs), ReleaseResult::kTimeout);
  playback.acknowledge(5);  // not in flight: ignored
  EXPECT_EQ(playback.wait_next(1, 50 * kMs, 10 * kMs), ReleaseResult::kTimeout);
  playback.acknowledge(0);
  EXPECT_EQ(playback.wait_next(1, 50 * kMs, 10 * kMs), ReleaseResult::kReleased);
  playback.acknowledge(0);  // stale duplicate: must not release frame 2
  EXPECT_EQ(playback.wait_next(2, 100 * kMs, 10 * kMs), ReleaseResult::kTimeout);
  EXPECT_EQ(playback.stats().timeouts, 3);
  EXPECT_EQ(clock.now_ns(), 0);  // lockstep ignores data time
}

TEST(PlaybackClock, LockstepWithAConsumerThreadDeliversEveryFrameOnceInOrder) {
  PlaybackClock playback(parse_playback_mode("lockstep"));
  std::atomic<int64_t> published{-1};
  std::atomic<int> in_flight{0};
  std::atomic<int> max_in_flight{0};
  std::atomic<bool> done{false};
  std::vector<int64_t> seen;
  std::thread consumer([&] {
    int64_t next = 0;
    while (!done || published.load() >= next) {
      if (published.load() >= next) {
        seen.push_back(next);
        in_flight--;
        playback.acknowledge(next++);
      } else {
        std::this_thread::yield();
      }
    }
  });
  constexpr int kN = 200;
  for (int i = 0; i < kN; ++i) {
    ASSERT_EQ(playback.wait_next(i, i * 50 * kMs), ReleaseResult::kReleased);
    const int now = ++in_flight;
    if (now > max_in_flight) max_in_flight = now;
    published = i;
  }
  done = true;
  consumer.join();
  ASSERT_EQ(seen.size(), static_cast<size_t>(kN));
  for (int i = 0; i < kN; ++i) EXPECT_EQ(seen[i], i);
  EXPECT_EQ(max_in_flight.load(), 1);
}

TEST(PlaybackClock, CancelWakesABlockedWait) {
  PlaybackClock playback(parse_playback_mode("lockstep"));
  ASSERT_EQ(playback.wait_next(0, 0), ReleaseResult::kReleased);
  std::thread canceller([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    playback.cancel();
  });
  EXPECT_EQ(playback.wait_next(1, 1, 60'000 * kMs), ReleaseResult::kCancelled);
  canceller.join();
  EXPECT_EQ(playback.wait_next(2, 2), ReleaseResult::kCancelled);
  playback.reset();
  EXPECT_EQ(playback.wait_next(0, 0), ReleaseResult::kReleased);
}

TEST(PlaybackClock, ParsesModes) {
  EXPECT_EQ(parse_playback_mode("realtime").mode, PlaybackMode::kRealtime);
  EXPECT_EQ(parse_playback_mode("lockstep").mode, PlaybackMode::kLockstep);
  EXPECT_EQ(parse_playback_mode("fast").mode, PlaybackMode::kAsFastAsPossible);
  EXPECT_DOUBLE_EQ(parse_playback_mode("x2").rate, 2.0);
  EXPECT_DOUBLE_EQ(parse_playback_mode("rate:0.25").rate, 0.25);
  EXPECT_EQ(to_string(parse_playback_mode("x2")), "x2");
  for (const char* bad : {"x0", "x-1", "xfoo", "rate:", "slow", "", "x2abc"})
    EXPECT_THROW(parse_playback_mode(bad), std::invalid_argument) << bad;
}

}  // namespace
}  // namespace kestrel::datasets
