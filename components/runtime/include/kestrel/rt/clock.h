// Time source for components: wall clock (system time) or data time (the newest stamp the
// process has seen on its inputs, so replay and lockstep runs are reproducible).
#pragma once

#include <atomic>
#include <cstdint>

#include "builtin_interfaces/msg/Time.h"

namespace kestrel::rt {

class Clock {
 public:
  enum class Kind { kWall, kData };
  explicit Clock(Kind kind = Kind::kWall) : kind_(kind) {}
  Kind kind() const { return kind_; }
  /// Nanoseconds since the epoch of the active time base.
  int64_t now_ns() const;
  double now_s() const { return static_cast<double>(now_ns()) * 1e-9; }
  /// Data time advances monotonically with observed input stamps (ignored for wall clocks).
  void observe(int64_t stamp_ns);

  static int64_t wall_ns();
  static int64_t monotonic_ns();

 private:
  Kind kind_;
  std::atomic<int64_t> data_ns_{0};
};

builtin_interfaces_msg_dds__Time_ to_time(int64_t ns);
int64_t to_ns(const builtin_interfaces_msg_dds__Time_& t);
inline double to_seconds(const builtin_interfaces_msg_dds__Time_& t) {
  return static_cast<double>(t.sec) + 1e-9 * static_cast<double>(t.nanosec);
}

}  // namespace kestrel::rt
