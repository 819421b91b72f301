// One interface over Kestrel's own SURF and OpenCV's detectors/descriptors.
//
// A "method" is "<detector>" or "<detector>-<descriptor>":
//   surf, surf128, usurf (upright), usurf128, sift, orb, akaze, kaze, brisk,
//   fast-orb, fast-brisk, gftt-orb, gftt-brisk, orb-brisk, ...
// Detectors: surf|usurf|surf128|usurf128 (Kestrel), orb, sift, akaze, kaze, brisk, fast, gftt
// (OpenCV 4.6 main modules). Descriptors: surf (64/128, float), sift (float), kaze (float),
// orb (binary 256 bit), brisk (binary 512 bit), akaze (binary MLDB 486 bit).
// A detector without its own descriptor (fast, gftt) defaults to orb.
//
// Units/frames: image pixels (x right, y down). Descriptors: CV_32F rows (L2) or CV_8U rows
// (Hamming) as reported by FeatureSet::binary.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <memory>
#include <string>
#include <vector>

#include "kestrel/features/surf.h"

namespace kestrel::features {

/// Keypoints + one descriptor row per keypoint.
struct FeatureSet {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;   ///< N rows; CV_32F (binary == false) or CV_8U (binary == true)
  bool binary = false;   ///< true: compare with Hamming distance, else L2
  size_t size() const { return keypoints.size(); }
};

/// Grid bucketing: at most `max_per_cell` strongest keypoints (by response) per cell so
/// features spread over the image. Disabled when cell_size_px <= 0 or max_per_cell <= 0.
struct BucketingOptions {
  int cell_size_px = 0;   ///< square cells, pixels
  int max_per_cell = 0;
};

struct FeatureOptions {
  std::string method = "surf";   ///< see the list at the top of this file
  int max_features = 1000;       ///< keep the strongest N after detection (0 = unlimited)
  BucketingOptions bucketing;    ///< applied before max_features
  SurfOptions surf;              ///< used by the surf family (its max_features is ignored)
  double fast_threshold = 20;    ///< FAST intensity threshold (0..255)
  double gftt_quality = 0.01;    ///< GFTT quality level
  double gftt_min_distance = 5;  ///< GFTT minimum distance between corners, px
  double akaze_threshold = 0.0008;
  double kaze_threshold = 0.0008;
  int brisk_threshold = 30;
};

struct ExtractionTimings {
  double detect_ms = 0;
  double describe_ms = 0;
};

/// Reduces `keypoints` to the strongest `max_per_cell` per grid cell (stable order by
/// response, descending). Returns the indices kept into the original vector.
std::vector<int> bucket_keypoints(const std::vector<cv::KeyPoint>& keypoints, const cv::Size& image_size,
                                  const BucketingOptions& options);

/// The names accepted in FeatureOptions::method (for --help and validation).
std::vector<std::string> known_methods();

class FeatureExtractor {
 public:
  /// Throws std::invalid_argument for an unknown method or nonsensical option values.
  explicit FeatureExtractor(FeatureOptions options);
  ~FeatureExtractor();
  FeatureExtractor(FeatureExtractor&&) noexcept;
  FeatureExtractor& operator=(FeatureExtractor&&) noexcept;

  /// Detect + describe on an 8-bit gray image (CV_8UC1; CV_8UC3 is converted). Throws
  /// kestrel::InputError (source "image") for empty images or other types.
  FeatureSet process(const cv::Mat& image);
  const ExtractionTimings& last_timings() const { return timings_; }
  /// Keypoints the detector found in the last image, before bucketing and max_features.
  int last_detected() const { return last_detected_; }
  /// Detector threshold of the surf family (Hessian determinant, intensities in [0,1]), so a
  /// caller can adapt it to the scene; 0 for other detectors.
  double surf_threshold() const;
  /// Sets it for the next process(). Throws std::logic_error for a non-SURF detector and
  /// std::invalid_argument for a negative threshold.
  void set_surf_threshold(double threshold);
  const FeatureOptions& options() const { return options_; }
  bool binary() const;

 private:
  struct Impl;
  FeatureOptions options_;
  ExtractionTimings timings_;
  int last_detected_ = 0;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kestrel::features
