// Rolling timing statistics for one processing stage (last 512 samples): median, p95, max.
// Thread-safe.
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

namespace kestrel::rt {

struct TimingSummary {
  std::string name;
  uint64_t count = 0;
  double last_ms = 0, median_ms = 0, p95_ms = 0, max_ms = 0;
};

class TimingStat {
 public:
  explicit TimingStat(std::string name) : name_(std::move(name)) {}
  void record(double ms);
  TimingSummary summary() const;

 private:
  std::string name_;
  mutable std::mutex mutex_;
  std::vector<double> window_;
  size_t next_ = 0;
  uint64_t count_ = 0;
  double last_ = 0, max_ = 0;
};

/// Records the scope's duration into a TimingStat.
class ScopedTimer {
 public:
  explicit ScopedTimer(TimingStat& stat) : stat_(stat), start_(std::chrono::steady_clock::now()) {}
  ~ScopedTimer() {
    stat_.record(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count());
  }

 private:
  TimingStat& stat_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace kestrel::rt
