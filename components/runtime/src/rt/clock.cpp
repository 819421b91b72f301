#include "kestrel/rt/clock.h"

#include <chrono>

namespace kestrel::rt {

int64_t Clock::wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

int64_t Clock::monotonic_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

int64_t Clock::now_ns() const { return kind_ == Kind::kWall ? wall_ns() : data_ns_.load(); }

void Clock::observe(int64_t stamp_ns) {
  int64_t current = data_ns_.load();
  while (stamp_ns > current && !data_ns_.compare_exchange_weak(current, stamp_ns)) {
  }
}

builtin_interfaces_msg_dds__Time_ to_time(int64_t ns) {
  builtin_interfaces_msg_dds__Time_ t;
  int64_t sec = ns / 1000000000;
  int64_t rem = ns % 1000000000;
  if (rem < 0) {
    rem += 1000000000;
    --sec;
  }
  t.sec = static_cast<int32_t>(sec);
  t.nanosec = static_cast<uint32_t>(rem);
  return t;
}

int64_t to_ns(const builtin_interfaces_msg_dds__Time_& t) {
  return static_cast<int64_t>(t.sec) * 1000000000 + static_cast<int64_t>(t.nanosec);
}

}  // namespace kestrel::rt
