// SURF (Speeded-Up Robust Features, Bay, Ess, Tuytelaars, Van Gool, CVIU 2008), written by
// Kestrel: Debian's OpenCV has no xfeatures2d.
//
// Pipeline: one integral image (int32) -> per octave box-filter Hessian response maps
// (Dxx, Dyy, Dxy by 8/8/16 integral lookups, det = Dxx*Dyy - (0.9*Dxy)^2, normalised by the
// filter area; intensities scaled to [0,1]) computed once per distinct filter size ->
// 3x3x3 non-maximum suppression -> quadratic (Taylor) interpolation in x, y and scale ->
// Haar-wavelet dominant orientation (radius 6s, wavelet 4s, Gaussian 2s, sliding pi/3
// window) -> 64-d descriptor (4x4 subregions of sum dx, |dx|, dy, |dy| from 2s Haar
// wavelets on a 20s window, Gaussian sigma 3.3s) or the 128-d "extended" variant.
//
// Units: keypoint positions in pixels of the input image (x right, y down, origin at the
// top-left pixel centre); KeyPoint::size = interpolated box-filter size in pixels (as
// OpenCV's SURF; the Gaussian scale is s = size * 1.2 / 9); angle in degrees [0,360),
// measured from +x towards +y in image coordinates (atan2(dy, dx)); response = Hessian
// determinant; class_id = 1 when the Laplacian (Dxx + Dyy) >= 0 (dark blob), else 0 -
// matchers may skip pairs with different class_id.
#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace kestrel::features {

struct SurfOptions {
  /// Minimum Hessian determinant (intensities in [0,1]). 0.0004 ~ OpenSURF's default;
  /// OpenCV's hessianThreshold=100 (0..255 intensities, different normalisation) is close
  /// to 0.00015 here.
  double hessian_threshold = 0.0002;
  int octaves = 4;            ///< Number of octaves (filter sizes double per octave).
  int intervals = 4;          ///< Response layers per octave (>= 3).
  int initial_step = 2;       ///< Sampling step (px) of the first octave; doubles per octave.
  bool extended = false;      ///< 128-d descriptor instead of 64-d.
  bool upright = false;       ///< U-SURF: skip orientation (angle 0), faster.
  int max_features = 0;       ///< Keep the strongest N (0 = all above threshold).
  int threads = 1;            ///< 1 or 2: response layers and descriptors in parallel.
};

/// Timings of the last call, milliseconds.
struct SurfTimings {
  double integral_ms = 0, responses_ms = 0, extrema_ms = 0, orientation_ms = 0, descriptor_ms = 0;
};

class Surf {
 public:
  explicit Surf(SurfOptions options = {});
  const SurfOptions& options() const { return options_; }
  /// Changes the detector threshold for the next detect() (same units as
  /// SurfOptions::hessian_threshold). Throws std::invalid_argument when negative or NaN.
  void set_hessian_threshold(double threshold);

  /// Detects interest points on an 8-bit single-channel image. Throws kestrel::InputError
  /// for an empty or non-CV_8UC1 image.
  std::vector<cv::KeyPoint> detect(const cv::Mat& gray);
  /// Computes orientation (unless upright) and descriptors for `keypoints` (modified in
  /// place: angle set; points too close to the border are kept, samples are clamped).
  /// `descriptors` becomes CV_32F, N x (64 | 128), each row L2-normalised.
  void compute(const cv::Mat& gray, std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors);
  /// compute() on the image given to the last detect()/detect_and_compute() call (reuses
  /// its integral image). Throws std::logic_error when no image was prepared.
  void compute_on_last_image(std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors);
  /// detect + compute sharing the integral image.
  void detect_and_compute(const cv::Mat& gray, std::vector<cv::KeyPoint>& keypoints,
                          cv::Mat& descriptors);
  int descriptor_size() const { return options_.extended ? 128 : 64; }
  const SurfTimings& last_timings() const { return timings_; }

 private:
  void prepare(const cv::Mat& gray);
  std::vector<cv::KeyPoint> detect_prepared();
  void compute_prepared(std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors);

  SurfOptions options_;
  SurfTimings timings_;
  cv::Mat integral_;  // CV_32S, (rows+1) x (cols+1)
  int rows_ = 0, cols_ = 0;
};

/// Kernel computing the Hessian response rows: "avx2", "sse2" or "generic" (unit-stride row
/// kernels, chosen at run time by CPU support) or "scalar" (the per-sample reference loop).
/// All give bit-identical responses (no FMA, same operation order).
std::string surf_simd_path();
/// Benchmarks only: false forces the scalar reference loop (process-wide, not thread-safe),
/// true restores the best kernel for this CPU. KESTREL_SIMD=scalar selects the reference at
/// start-up.
void set_surf_simd_enabled(bool enabled);

}  // namespace kestrel::features
