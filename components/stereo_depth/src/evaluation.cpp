#include "kestrel/stereo_depth/evaluation.h"

#include <cmath>
#include <stdexcept>

namespace kestrel::stereo {

DisparityErrors evaluate_disparity(const cv::Mat& estimate, const cv::Mat& gt, const cv::Mat& mask) {
  if (estimate.size() != gt.size()) throw std::invalid_argument("estimate and ground truth differ in size");
  if (!mask.empty() && mask.size() != gt.size()) throw std::invalid_argument("mask and ground truth differ in size");
  CV_Assert(estimate.type() == CV_32F && gt.type() == CV_32F);
  DisparityErrors e;
  long b1 = 0, b2 = 0, b4 = 0, have = 0;
  double abs_sum = 0;
  for (int y = 0; y < gt.rows; ++y) {
    const float* g = gt.ptr<float>(y);
    const float* d = estimate.ptr<float>(y);
    const uint8_t* m = mask.empty() ? nullptr : mask.ptr<uint8_t>(y);
    for (int x = 0; x < gt.cols; ++x) {
      if (!std::isfinite(g[x]) || (m && !m[x])) continue;
      ++e.evaluated;
      if (!std::isfinite(d[x])) {
        ++b1, ++b2, ++b4;
        continue;
      }
      ++have;
      const double err = std::fabs(static_cast<double>(d[x]) - g[x]);
      abs_sum += err;
      b1 += err > 1.0;
      b2 += err > 2.0;
      b4 += err > 4.0;
    }
  }
  if (e.evaluated > 0) {
    e.bad1 = 100.0 * b1 / e.evaluated;
    e.bad2 = 100.0 * b2 / e.evaluated;
    e.bad4 = 100.0 * b4 / e.evaluated;
    e.density = 100.0 * have / e.evaluated;
  }
  e.avg_abs_error = have > 0 ? abs_sum / have : 0.0;
  return e;
}

}  // namespace kestrel::stereo
