#include "kestrel/rt/timing.h"

#include <algorithm>

namespace kestrel::rt {

namespace {
constexpr size_t kWindow = 512;
}

void TimingStat::record(double ms) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (window_.size() < kWindow) {
    window_.push_back(ms);
  } else {
    window_[next_] = ms;
    next_ = (next_ + 1) % kWindow;
  }
  ++count_;
  last_ = ms;
  max_ = std::max(max_, ms);
}

TimingSummary TimingStat::summary() const {
  TimingSummary s;
  s.name = name_;
  std::vector<double> sorted;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    sorted = window_;
    s.count = count_;
    s.last_ms = last_;
    s.max_ms = max_;
  }
  if (!sorted.empty()) {
    std::sort(sorted.begin(), sorted.end());
    s.median_ms = sorted[sorted.size() / 2];
    s.p95_ms = sorted[std::min(sorted.size() - 1, static_cast<size_t>(0.95 * static_cast<double>(sorted.size())))];
  }
  return s;
}

}  // namespace kestrel::rt
