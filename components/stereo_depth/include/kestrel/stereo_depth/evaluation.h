// Disparity accuracy against ground truth (Middlebury-style metrics).
#pragma once

#include <opencv2/core.hpp>

namespace kestrel::stereo {

struct DisparityErrors {
  long evaluated = 0;      ///< GT-valid pixels inside the mask
  double bad1 = 0, bad2 = 0, bad4 = 0;  ///< % of evaluated pixels with |error| > N px OR no estimate
  double avg_abs_error = 0;  ///< px, mean |error| over pixels that have an estimate
  double density = 0;        ///< % of evaluated pixels that have an estimate
};

/// `estimate`, `gt`: CV_32F px, NaN = invalid/unknown. `mask` (optional, CV_8U): only
/// pixels where mask != 0 are evaluated (e.g. Middlebury nonocc). Invalid estimates count as
/// bad, so a sparse map cannot look better than it is. Throws std::invalid_argument on size
/// mismatch.
DisparityErrors evaluate_disparity(const cv::Mat& estimate, const cv::Mat& gt, const cv::Mat& mask = cv::Mat());

}  // namespace kestrel::stereo
