// Dense stereo matching on rectified 8-bit grey images, written for Kestrel.
//
// Convention (same as Middlebury and OpenCV): a left pixel (u, v) with disparity d sees the
// same scene point as the right pixel (u - d, v). Disparities are in pixels; the output is a
// CV_32FC1 map of the left image's size, invalid pixels are NaN.
//
// Methods:
//  - block matching (BM) over a block_size x block_size window with the thesis' costs
//    SAD (eq. 3.26), SSD (eq. 3.25) and NCC (eq. 3.27); SAD/SSD optionally on an x-Sobel
//    prefiltered image (clipped at prefilter_cap, as in classic BM) for robustness to
//    brightness differences between the cameras. Running box sums, one pass per row.
//  - semi-global matching (SGM, Hirschmueller 2008) with 4 or 8 paths, census (9x7) or
//    Birchfield-Tomasi pixel cost, smoothness penalties P1/P2. 8-bit path costs, 16-bit sums.
// Post-processing (all methods): uniqueness ratio, left-right consistency check, speckle
// filter, parabola sub-pixel refinement.
#pragma once

#include <opencv2/core.hpp>

#include <string>

namespace kestrel::stereo {

enum class MatchMethod { kBmSad, kBmSsd, kBmNcc, kSgm };
enum class SgmCost { kCensus, kBirchfieldTomasi };

/// Parses "bm-sad", "bm-ssd", "bm-ncc", "sgm" / "census", "bt"; throws std::invalid_argument.
MatchMethod parse_method(const std::string& name);
std::string method_name(MatchMethod method);
SgmCost parse_sgm_cost(const std::string& name);

struct DisparityOptions {
  MatchMethod method = MatchMethod::kSgm;
  /// Searched disparities are [min_disparity, max_disparity) px; the range width must be
  /// a positive multiple of 16 (SIMD width), at most 256.
  int min_disparity = 0;
  int max_disparity = 64;
  /// BM window side (odd, 3..31). Unused by SGM.
  int block_size = 9;
  /// BM SAD/SSD: match x-Sobel responses clipped to [-cap, cap] instead of raw intensity.
  bool prefilter = true;
  int prefilter_cap = 31;
  /// SGM: 4 (horizontal + vertical) or 8 (plus diagonals) aggregation paths.
  /// Default 4: on the Middlebury pairs as accurate as 8 paths (bad-2.0 within 0.15 points,
  /// both below OpenCV StereoSGBM) at about two thirds of the time; see docs/stereo_depth.md.
  int sgm_paths = 4;
  SgmCost sgm_cost = SgmCost::kCensus;
  /// SGM smoothness penalties in cost units (census: Hamming distance 0..31; BT: x-Sobel
  /// levels clipped at 63). Need 0 < P1 < P2 <= 190 (8-bit path costs).
  int p1 = 8;
  int p2 = 90;
  /// A match is rejected when another disparity (not a neighbour of the best) costs at
  /// most best * (1 + uniqueness_ratio / 100). 0 disables the test; -1 (default) picks the
  /// method's default: 10 for BM, 0 for SGM (the aggregated SGM costs are already decisive
  /// and the LR check removes what uniqueness would).
  int uniqueness_ratio = -1;
  /// Left-right consistency: recompute the right image's disparities from the same costs and
  /// reject pixels where |d_left(u) - d_right(u - d)| > lr_max_diff px.
  bool lr_check = true;
  int lr_max_diff = 3;

  /// uniqueness_ratio with -1 resolved for `method`.
  int effective_uniqueness() const {
    return uniqueness_ratio >= 0 ? uniqueness_ratio : (method == MatchMethod::kSgm ? 0 : 10);
  }
  /// Speckle filter: 4-connected regions (neighbours within speckle_range px) smaller than
  /// speckle_window pixels are invalidated. speckle_window 0 disables it.
  int speckle_window = 100;
  float speckle_range = 2.0f;
  /// Parabola fit through the costs at d-1, d, d+1.
  bool subpixel = true;
  /// 1 or 2 threads (image split into horizontal bands with overlap).
  int threads = 1;
  /// Use the portable scalar kernels even when SIMD is available (for testing/benchmarks).
  bool force_scalar = false;

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// Computes disparity maps; holds no per-frame state, so compute() is const and can be
/// called concurrently from several threads.
class DisparityMatcher {
 public:
  /// Throws std::invalid_argument for invalid options (see DisparityOptions::validate).
  explicit DisparityMatcher(const DisparityOptions& options = {});
  const DisparityOptions& options() const { return options_; }

  /// `left`, `right`: rectified CV_8UC1 (or CV_8UC3 BGR, converted to grey) images of the
  /// same size, at least block_size and 16 px large. Throws kestrel::InputError otherwise
  /// (source "left image"/"right image", field "size"/"encoding"/"data").
  /// Returns CV_32FC1 disparities in px, NaN = invalid.
  cv::Mat compute(const cv::Mat& left, const cv::Mat& right) const;

  /// The kernel set compute() uses with these options: "avx2", "sse2", "neon" or "scalar".
  std::string simd_path() const;

 private:
  DisparityOptions options_;
};

/// Best instruction set compiled in and supported by this CPU ("avx2", "sse2", "neon", "scalar").
std::string best_simd_path();

/// Invalidates (sets NaN) 4-connected regions of similar disparity smaller than max_size.
void filter_speckles(cv::Mat* disparity, int max_size, float max_diff);

}  // namespace kestrel::stereo
