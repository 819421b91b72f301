#include "kestrel/stereo_depth/rectifier.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <stdexcept>

#include "kestrel/common/error.h"

namespace kestrel::stereo {
namespace {

cv::Mat mat3(const std::array<double, 9>& a) { return cv::Mat(3, 3, CV_64F, const_cast<double*>(a.data())).clone(); }
cv::Mat mat34(const std::array<double, 12>& a) {
  return cv::Mat(3, 4, CV_64F, const_cast<double*>(a.data())).clone();
}
bool all_zero(const std::array<double, 12>& a) {
  for (double v : a)
    if (v != 0.0) return false;
  return true;
}
void check_finite(const double* v, size_t n, const std::string& field) {
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) throw InputError("calibration", field, "not finite");
}

}  // namespace

Rectifier::Rectifier(const StereoCalibration& calib) : rectified_(calib) {
  width_ = calib.width;
  height_ = calib.height;
  if (width_ <= 0 || height_ <= 0) throw InputError("calibration", "width/height", "must be positive");
  if (calib.rectified) {
    identity_ = true;
    return;
  }
  if (!calib.has_raw) throw InputError("calibration", "left/right", "rectified=false needs the raw camera models");
  check_finite(calib.left.K.data(), 9, "left.K");
  check_finite(calib.right.K.data(), 9, "right.K");
  check_finite(calib.left.D.data(), calib.left.D.size(), "left.D");
  check_finite(calib.right.D.data(), calib.right.D.size(), "right.D");
  check_finite(calib.R_left_to_right.data(), 9, "R_left_to_right");
  check_finite(calib.T_left_to_right.data(), 3, "T_left_to_right");
  const cv::Size size(width_, height_);
  const cv::Mat K1 = mat3(calib.left.K), K2 = mat3(calib.right.K);
  const cv::Mat D1(calib.left.D, true), D2(calib.right.D, true);
  cv::Mat R1, R2, P1, P2;
  if (all_zero(calib.left.P) || all_zero(calib.right.P)) {
    const cv::Mat R = mat3(calib.R_left_to_right);
    const cv::Mat T(3, 1, CV_64F, const_cast<double*>(calib.T_left_to_right.data()));
    cv::Mat Q;
    cv::stereoRectify(K1, D1, K2, D2, size, R, T.clone(), R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, 0.0, size);
  } else {
    R1 = mat3(calib.left.R);
    R2 = mat3(calib.right.R);
    P1 = mat34(calib.left.P);
    P2 = mat34(calib.right.P);
  }
  const double fx = P1.at<double>(0, 0);
  if (!(fx > 0) || std::fabs(P2.at<double>(1, 3)) > 1e-6 * std::fabs(P2.at<double>(0, 3)) + 1e-9)
    throw InputError("calibration", "right.P", "not a horizontal stereo rectification (P2 needs Ty = 0)");
  const double baseline = -P2.at<double>(0, 3) / P2.at<double>(0, 0);
  if (!(baseline > 0)) throw InputError("calibration", "right.P", "baseline must be positive (right camera at +x)");
  cv::initUndistortRectifyMap(K1, D1, R1, P1, size, CV_32FC1, map_lx_, map_ly_);
  cv::initUndistortRectifyMap(K2, D2, R2, P2, size, CV_32FC1, map_rx_, map_ry_);
  identity_ = false;
  rectified_.rectified = true;
  rectified_.fx = fx;
  rectified_.fy = P1.at<double>(1, 1);
  rectified_.cx = P1.at<double>(0, 2);
  rectified_.cy = P1.at<double>(1, 2);
  rectified_.baseline_m = baseline;
  for (int i = 0; i < 9; ++i) {
    rectified_.left.R[i] = R1.at<double>(i / 3, i % 3);
    rectified_.right.R[i] = R2.at<double>(i / 3, i % 3);
  }
  for (int i = 0; i < 12; ++i) {
    rectified_.left.P[i] = P1.at<double>(i / 4, i % 4);
    rectified_.right.P[i] = P2.at<double>(i / 4, i % 4);
  }
}

void Rectifier::rectify(const cv::Mat& left_raw, const cv::Mat& right_raw, cv::Mat* left, cv::Mat* right) const {
  const cv::Size size(width_, height_);
  if (left_raw.size() != size || right_raw.size() != size)
    throw std::invalid_argument("image size " + std::to_string(left_raw.cols) + "x" + std::to_string(left_raw.rows) +
                                " / " + std::to_string(right_raw.cols) + "x" + std::to_string(right_raw.rows) +
                                " does not match the calibration " + std::to_string(width_) + "x" +
                                std::to_string(height_));
  if (identity_) {
    *left = left_raw;
    *right = right_raw;
    return;
  }
  cv::remap(left_raw, *left, map_lx_, map_ly_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::remap(right_raw, *right, map_rx_, map_ry_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
}

}  // namespace kestrel::stereo
