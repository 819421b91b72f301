#include "kestrel/datasets/playback_clock.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace kestrel::datasets {

int64_t SteadyClock::now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void SteadyClock::sleep_ns(int64_t ns) {
  if (ns > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(ns));
}

int64_t FakeClock::now_ns() {
  std::lock_guard<std::mutex> lock(mutex_);
  return now_;
}

void FakeClock::sleep_ns(int64_t ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (ns > 0) now_ += ns;
}

PlaybackOptions parse_playback_mode(const std::string& text) {
  PlaybackOptions o;
  if (text == "realtime") return o;
  if (text == "lockstep") {
    o.mode = PlaybackMode::kLockstep;
    return o;
  }
  if (text == "as_fast_as_possible" || text == "fast") {
    o.mode = PlaybackMode::kAsFastAsPossible;
    return o;
  }
  std::string number;
  if (text.size() > 1 && text[0] == 'x') number = text.substr(1);
  else if (text.rfind("rate:", 0) == 0) number = text.substr(5);
  if (!number.empty()) {
    char* end = nullptr;
    const double rate = std::strtod(number.c_str(), &end);
    if (*end == '\0' && std::isfinite(rate) && rate > 0) {
      o.mode = PlaybackMode::kRate;
      o.rate = rate;
      return o;
    }
  }
  throw std::invalid_argument("unknown playback mode '" + text +
                              "' (realtime | xN | rate:N with N > 0 | lockstep | as_fast_as_possible)");
}

std::string to_string(const PlaybackOptions& o) {
  switch (o.mode) {
    case PlaybackMode::kRealtime: return "realtime";
    case PlaybackMode::kLockstep: return "lockstep";
    case PlaybackMode::kAsFastAsPossible: return "as_fast_as_possible";
    case PlaybackMode::kRate: {
      std::ostringstream os;
      os << "x" << o.rate;
      return os.str();
    }
  }
  return "?";
}

PlaybackClock::PlaybackClock(const PlaybackOptions& options, Clock* clock)
    : options_(options), clock_(clock ? clock : &steady_) {
  if (options_.mode == PlaybackMode::kRate && !(options_.rate > 0 && std::isfinite(options_.rate)))
    throw std::invalid_argument("playback rate must be a positive finite number");
  if (options_.mode == PlaybackMode::kRealtime) options_.rate = 1.0;
}

int64_t PlaybackClock::due_ns(int64_t t_ns) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const double scaled = static_cast<double>(t_ns - t0_ns_) / options_.rate;
  return wall0_ns_ + static_cast<int64_t>(std::llround(scaled));
}

ReleaseResult PlaybackClock::wait_next(int64_t seq, int64_t t_ns, int64_t timeout_ns) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (cancelled_) return ReleaseResult::kCancelled;
  if (started_ && t_ns < last_t_ns_) throw std::invalid_argument("playback time stamps must not decrease");

  if (options_.mode == PlaybackMode::kLockstep) {
    if (awaiting_ack_) {
      const int64_t timeout = timeout_ns < 0 ? options_.lockstep_timeout_ns : timeout_ns;
      const bool acked = cv_.wait_for(lock, std::chrono::nanoseconds(timeout),
                                      [&] { return !awaiting_ack_ || cancelled_; });
      if (cancelled_) return ReleaseResult::kCancelled;
      if (!acked) {
        ++stats_.timeouts;
        return ReleaseResult::kTimeout;
      }
    }
    awaiting_ack_ = true;
    in_flight_ = seq;
  } else if (options_.mode == PlaybackMode::kRealtime || options_.mode == PlaybackMode::kRate) {
    if (!started_) {
      t0_ns_ = t_ns;
      wall0_ns_ = clock_->now_ns();
    }
    const int64_t due =
        wall0_ns_ + static_cast<int64_t>(std::llround(static_cast<double>(t_ns - t0_ns_) / options_.rate));
    for (;;) {
      const int64_t now = clock_->now_ns();
      if (now >= due) {
        const int64_t lateness = now - due;
        if (lateness > 1'000'000) ++stats_.late;
        stats_.max_lateness_ns = std::max(stats_.max_lateness_ns, lateness);
        break;
      }
      // Sleep unlocked in slices so acknowledge()/cancel() from other threads never block on us.
      const int64_t slice = std::min(due - now, options_.max_sleep_slice_ns);
      lock.unlock();
      clock_->sleep_ns(slice);
      lock.lock();
      if (cancelled_) return ReleaseResult::kCancelled;
    }
  }
  started_ = true;
  last_t_ns_ = t_ns;
  ++stats_.released;
  return ReleaseResult::kReleased;
}

void PlaybackClock::acknowledge(int64_t seq) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!awaiting_ack_ || seq != in_flight_) return;
    awaiting_ack_ = false;
  }
  cv_.notify_all();
}

void PlaybackClock::cancel() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    cancelled_ = true;
  }
  cv_.notify_all();
}

void PlaybackClock::reset() {
  std::lock_guard<std::mutex> lock(mutex_);
  cancelled_ = false;
  started_ = false;
  awaiting_ack_ = false;
  in_flight_ = -1;
  stats_ = SchedulerStats{};
}

SchedulerStats PlaybackClock::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

}  // namespace kestrel::datasets
