// Synthetic stereo pairs with exactly known disparity for the stereo_depth tests.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <fstream>
#include <random>
#include <string>

namespace kestrel::stereo::test {

/// Band-limited random texture of size (w x h) at `up` times the resolution.
inline cv::Mat random_texture(int w, int h, unsigned seed, double blur = 1.0) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> u(0, 255);
  cv::Mat t(h, w, CV_8U);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) t.at<uint8_t>(y, x) = static_cast<uint8_t>(u(rng));
  if (blur > 0) cv::GaussianBlur(t, t, cv::Size(0, 0), blur);
  cv::normalize(t, t, 0, 255, cv::NORM_MINMAX);
  return t;
}

/// Left/right pair of a fronto-parallel textured plane at disparity d (may be fractional):
/// rendered at 8x resolution and area-averaged, so the sub-pixel shift is exact.
inline void shifted_pair(int w, int h, double d, unsigned seed, cv::Mat* left, cv::Mat* right) {
  const int up = 8;
  const int margin = 80;
  cv::Mat tex = random_texture((w + 2 * margin) * up, h * up, seed, 0.0);
  cv::GaussianBlur(tex, tex, cv::Size(0, 0), 1.5 * up);
  cv::normalize(tex, tex, 0, 255, cv::NORM_MINMAX);
  const int shift = static_cast<int>(std::lround(d * up));
  const cv::Mat l = tex(cv::Rect(margin * up, 0, w * up, h * up));
  const cv::Mat r = tex(cv::Rect(margin * up + shift, 0, w * up, h * up));
  // Right pixel u sees scene column u + d: right(u) = left(u + d).
  cv::resize(l, *left, cv::Size(w, h), 0, 0, cv::INTER_AREA);
  cv::resize(r, *right, cv::Size(w, h), 0, 0, cv::INTER_AREA);
}

inline bool file_exists(const std::string& p) { return std::ifstream(p).good(); }

}  // namespace kestrel::stereo::test
