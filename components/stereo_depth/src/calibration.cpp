#include "kestrel/stereo_depth/calibration.h"

#include <glob.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

#include "kestrel/common/error.h"
#include "kestrel/stereo_depth/image_io.h"

namespace kestrel::stereo {

std::vector<std::string> glob_sorted(const std::string& pattern) {
  std::vector<std::string> out;
  glob_t g{};
  if (::glob(pattern.c_str(), 0, nullptr, &g) == 0)
    for (size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  globfree(&g);
  std::sort(out.begin(), out.end());
  return out;
}

namespace {

bool find_corners(const cv::Mat& gray, cv::Size board, std::vector<cv::Point2f>* corners) {
  const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE;
  if (!cv::findChessboardCorners(gray, board, *corners, flags)) return false;
  cv::cornerSubPix(gray, *corners, cv::Size(11, 11), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01));
  return true;
}

template <size_t N>
void copy_to(const cv::Mat& m, std::array<double, N>* a) {
  CV_Assert(m.total() == N);
  cv::Mat d;
  m.convertTo(d, CV_64F);
  for (size_t i = 0; i < N; ++i) (*a)[i] = d.at<double>(static_cast<int>(i / d.cols), static_cast<int>(i % d.cols));
}

}  // namespace

ChessboardCalibrationResult calibrate_stereo(const std::vector<std::string>& left,
                                             const std::vector<std::string>& right,
                                             const ChessboardCalibrationOptions& o) {
  if (left.size() != right.size())
    throw InputError("--left/--right", "", "different numbers of left (" + std::to_string(left.size()) +
                                                ") and right (" + std::to_string(right.size()) + ") images");
  if (o.board_cols < 2 || o.board_rows < 2 || !(o.square_m > 0))
    throw InputError("--board/--square", "", "board needs >= 2x2 inner corners and a positive square size");
  const cv::Size board(o.board_cols, o.board_rows);
  std::vector<cv::Point3f> object;
  for (int r = 0; r < board.height; ++r)
    for (int c = 0; c < board.width; ++c)
      object.emplace_back(static_cast<float>(c * o.square_m), static_cast<float>(r * o.square_m), 0.0f);
  ChessboardCalibrationResult res;
  std::vector<std::vector<cv::Point3f>> obj_pts;
  std::vector<std::vector<cv::Point2f>> lpts, rpts;
  cv::Size size;
  for (size_t i = 0; i < left.size(); ++i) {
    const cv::Mat l = load_gray(left[i]), r = load_gray(right[i]);
    if (size.area() == 0) size = l.size();
    if (l.size() != size || r.size() != size)
      throw InputError(l.size() != size ? left[i] : right[i], "", "image size differs from the first pair");
    std::vector<cv::Point2f> cl, cr;
    const bool fl = find_corners(l, board, &cl), fr = find_corners(r, board, &cr);
    const std::string name = left[i] + "|" + right[i];
    if (!fl || !fr) {
      res.rejected_pairs.push_back(name + ": board not found in " + (!fl && !fr ? "both images" : !fl ? "left" : "right"));
      continue;
    }
    res.used_pairs.push_back(name);
    obj_pts.push_back(object);
    lpts.push_back(cl);
    rpts.push_back(cr);
  }
  if (obj_pts.size() < 3)
    throw InputError("--left/--right", "", "only " + std::to_string(obj_pts.size()) +
                                               " pairs with a detected board (need >= 3)");
  cv::Mat K1, D1, K2, D2, R, T, E, F;
  std::vector<cv::Mat> rv, tv;
  cv::calibrateCamera(obj_pts, lpts, size, K1, D1, rv, tv);
  cv::calibrateCamera(obj_pts, rpts, size, K2, D2, rv, tv);
  res.rms_px = cv::stereoCalibrate(obj_pts, lpts, rpts, K1, D1, K2, D2, size, R, T, E, F,
                                   cv::CALIB_USE_INTRINSIC_GUESS,
                                   cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-6));
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(K1, D1, K2, D2, size, R, T, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, o.rectify_alpha, size);
  // Epipolar error: |y_left - y_right| of the rectified corners.
  double err = 0;
  long n = 0;
  for (size_t i = 0; i < lpts.size(); ++i) {
    std::vector<cv::Point2f> ul, ur;
    cv::undistortPoints(lpts[i], ul, K1, D1, R1, P1);
    cv::undistortPoints(rpts[i], ur, K2, D2, R2, P2);
    for (size_t j = 0; j < ul.size(); ++j, ++n) err += std::fabs(ul[j].y - ur[j].y);
  }
  res.epipolar_error_px = n ? err / n : 0;
  StereoCalibration& c = res.calibration;
  c.width = size.width;
  c.height = size.height;
  c.rectified = false;
  c.has_raw = true;
  copy_to(K1, &c.left.K);
  copy_to(K2, &c.right.K);
  D1.reshape(1, 1).convertTo(D1, CV_64F);
  D2.reshape(1, 1).convertTo(D2, CV_64F);
  c.left.D.assign(D1.begin<double>(), D1.end<double>());
  c.right.D.assign(D2.begin<double>(), D2.end<double>());
  copy_to(R1, &c.left.R);
  copy_to(R2, &c.right.R);
  copy_to(P1, &c.left.P);
  copy_to(P2, &c.right.P);
  copy_to(R, &c.R_left_to_right);
  copy_to(T, &c.T_left_to_right);
  c.fx = P1.at<double>(0, 0);
  c.fy = P1.at<double>(1, 1);
  c.cx = P1.at<double>(0, 2);
  c.cy = P1.at<double>(1, 2);
  c.baseline_m = -P2.at<double>(0, 3) / P2.at<double>(0, 0);
  return res;
}

}  // namespace kestrel::stereo
