// Playback scheduling for recorded stereo streams (pure; no DDS, no threads of its own).
//
// The player calls wait_next(seq, t_ns) before publishing each sample; it returns when the
// sample may be released:
//   realtime            release at wall time  w0 + (t_ns - t0)            (first sample: now)
//   rate xN             release at wall time  w0 + (t_ns - t0) / N        (N > 0; x2 = twice as fast)
//   lockstep            release as soon as the consumer acknowledged the previously released
//                       sample (acknowledge(seq) from any thread); the first sample goes at once.
//                       Deterministic: the consumer sees every frame exactly once, in order,
//                       and never more than one unacknowledged frame is in flight.
//   as_fast_as_possible release immediately.
// A player that falls behind in realtime/rate mode releases late frames immediately (it does
// not drop them); SchedulerStats::late counts them.
// Timing uses a Clock (SteadyClock by default, FakeClock in tests). All public methods are
// thread-safe; cancel() wakes a blocked wait_next() (returns kCancelled).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>

namespace kestrel::datasets {

/// Monotonic time source, ns.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual int64_t now_ns() = 0;
  /// Sleeps about `ns` (> 0). A fake clock just advances.
  virtual void sleep_ns(int64_t ns) = 0;
};

/// std::chrono::steady_clock.
class SteadyClock : public Clock {
 public:
  int64_t now_ns() override;
  void sleep_ns(int64_t ns) override;
};

/// Deterministic clock for tests: sleep_ns advances the time instantly. Thread-safe.
class FakeClock : public Clock {
 public:
  explicit FakeClock(int64_t start_ns = 0) : now_(start_ns) {}
  int64_t now_ns() override;
  void sleep_ns(int64_t ns) override;
  void advance(int64_t ns) { sleep_ns(ns); }

 private:
  std::mutex mutex_;
  int64_t now_;
};

enum class PlaybackMode { kRealtime, kRate, kLockstep, kAsFastAsPossible };

struct PlaybackOptions {
  PlaybackMode mode = PlaybackMode::kRealtime;
  double rate = 1.0;                         ///< speed factor for kRate (> 0)
  int64_t lockstep_timeout_ns = 5'000'000'000;  ///< kLockstep: max wait for the acknowledgement
  int64_t max_sleep_slice_ns = 20'000'000;   ///< realtime waits sleep in slices so cancel() is prompt
};

/// "realtime", "lockstep", "as_fast_as_possible" (or "fast"), "xN" / "rate:N" (e.g. "x2",
/// "rate:0.5"). Throws std::invalid_argument naming the text.
PlaybackOptions parse_playback_mode(const std::string& text);
std::string to_string(const PlaybackOptions& options);

enum class ReleaseResult { kReleased, kTimeout, kCancelled };

struct SchedulerStats {
  int64_t released = 0;
  int64_t late = 0;            ///< realtime/rate: released after their due time (> 1 ms)
  int64_t timeouts = 0;        ///< lockstep: acknowledgement not received in time
  int64_t max_lateness_ns = 0;
};

class PlaybackClock {
 public:
  /// `clock` must outlive the PlaybackClock; nullptr = an internal SteadyClock.
  explicit PlaybackClock(const PlaybackOptions& options = {}, Clock* clock = nullptr);

  /// Blocks until sample `seq` with data time `t_ns` may be released. Time stamps must not
  /// decrease. Lockstep: waits at most `timeout_ns` (< 0 = Options::lockstep_timeout_ns) for
  /// the acknowledgement of the previously released sample; on kTimeout nothing is released
  /// and the call may be repeated.
  ReleaseResult wait_next(int64_t seq, int64_t t_ns, int64_t timeout_ns = -1);

  /// The consumer finished sample `seq`. Acknowledging anything but the last released
  /// sample is ignored (stale or duplicate acknowledgements cannot release extra frames).
  void acknowledge(int64_t seq);

  /// Wakes and fails any current and future wait_next(); reset() re-arms.
  void cancel();
  void reset();

  /// Wall time (Clock ns) at which a sample with data time t_ns is due; only meaningful
  /// in realtime/rate mode after the first release.
  int64_t due_ns(int64_t t_ns) const;
  SchedulerStats stats() const;
  const PlaybackOptions& options() const { return options_; }

 private:
  PlaybackOptions options_;
  SteadyClock steady_;
  Clock* clock_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool started_ = false;
  bool cancelled_ = false;
  int64_t t0_ns_ = 0;
  int64_t wall0_ns_ = 0;
  int64_t last_t_ns_ = 0;
  int64_t in_flight_ = -1;      ///< lockstep: seq released but not yet acknowledged (-1 = none)
  bool awaiting_ack_ = false;
  SchedulerStats stats_;
};

}  // namespace kestrel::datasets
