// Descriptor matching: brute force (L2 for float, Hamming for binary descriptors; SIMD
// kernels with a portable fallback), FLANN (KD-tree for float, LSH for binary), Lowe's
// ratio test (0.6 as the thesis), mutual (cross) check, and geometry-constrained matching
// for rectified stereo pairs and for temporal matching around predicted positions.
//
// All distances are in descriptor units (L2 norm, or Hamming bit count). Positions in pixels.
#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "kestrel/features/features.h"

namespace kestrel::features {

struct MatchOptions {
  double ratio = 0.6;          ///< best < ratio * second best (<= 0 or >= 1 disables)
  bool mutual = true;          ///< keep only pairs that are each other's best match
  double max_distance = 0;     ///< reject matches with distance above this (0 = no limit)
  bool check_class_id = true;  ///< skip pairs with different KeyPoint::class_id (SURF Laplacian sign)
};

/// One match: index into the query set, index into the train set, descriptor distance.
struct Match {
  int query = -1;
  int train = -1;
  float distance = 0;
};

/// Brute force over all pairs.
std::vector<Match> match_brute_force(const FeatureSet& query, const FeatureSet& train,
                                     const MatchOptions& options = {});
/// Approximate nearest neighbours with OpenCV FLANN (KD-tree / LSH), same filters.
std::vector<Match> match_flann(const FeatureSet& query, const FeatureSet& train,
                               const MatchOptions& options = {});

/// Rectified stereo: a left keypoint (u, v) may match right keypoints with
/// |v_r - v| <= max_dy and min_disparity <= u - u_r <= max_disparity.
struct StereoMatchOptions {
  MatchOptions match;
  double max_dy = 1.5;           ///< px
  double min_disparity = 0.5;    ///< px (> 0 rejects points at infinity)
  double max_disparity = 160.0;  ///< px
};
std::vector<Match> match_stereo(const FeatureSet& left, const FeatureSet& right,
                                const StereoMatchOptions& options = {});

/// Windowed matching: query i may match train keypoints within `radius` px of
/// predicted[i] (predicted.size() == query.size(); NaN prediction = skip query i).
std::vector<Match> match_in_window(const FeatureSet& query, const FeatureSet& train,
                                   const std::vector<cv::Point2f>& predicted, double radius,
                                   const MatchOptions& options = {});

/// Distance between row a of `A` and row b of `B` (L2 or Hamming by type).
float descriptor_distance(const cv::Mat& A, int a, const cv::Mat& B, int b);

/// "avx2", "sse2", "neon" or "scalar": the kernel the distance functions use on this CPU.
std::string simd_path();
/// Benchmarks only: false forces the scalar kernels (process-wide, not thread-safe), true
/// restores the best kernel for this CPU. The KESTREL_SIMD=scalar environment variable has
/// the same effect at start-up.
void set_simd_enabled(bool enabled);

}  // namespace kestrel::features
