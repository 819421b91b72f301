// Small statistics helpers for the planner benchmarks (CLI only).
#pragma once

#include <algorithm>
#include <vector>

namespace kestrel::planning::bench {

inline double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = q * double(v.size() - 1);
  const size_t lo = size_t(pos);
  const size_t hi = std::min(v.size() - 1, lo + 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - double(lo));
}
inline double median(const std::vector<double>& v) { return percentile(v, 0.5); }

}  // namespace kestrel::planning::bench
