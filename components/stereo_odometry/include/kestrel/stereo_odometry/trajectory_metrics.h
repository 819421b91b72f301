// Small trajectory metrics for VO tests and `kestrel odometry run --groundtruth`:
// timestamp association, SE(3) Umeyama alignment and ATE RMSE. (The evaluation component
// owns the full metrics suite; this is the minimum VO needs to check itself.)
#pragma once

#include <Eigen/Geometry>

#include <vector>

#include "kestrel/common/trajectory_io.h"

namespace kestrel::stereo_odometry {

/// Pairs (estimate index, ground-truth index) whose stamps differ by at most max_dt seconds
/// (nearest ground-truth stamp for each estimate). Both trajectories sorted by time.
std::vector<std::pair<size_t, size_t>> associate(const Trajectory& estimate, const Trajectory& groundtruth,
                                                 double max_dt = 0.02);

/// Rigid (rotation + translation, no scale) least-squares alignment mapping `from` onto `to`
/// (Umeyama 1991). Requires >= 3 points; returns identity otherwise.
Eigen::Isometry3d umeyama_se3(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to);

struct AteResult {
  size_t pairs = 0;
  double rmse_m = 0, max_m = 0;
  /// Largest distance of the (unaligned) estimate from its first position, metres.
  double max_excursion_m = 0;
  /// |last - first| of estimate and ground truth positions, metres.
  double estimate_travel_m = 0, groundtruth_travel_m = 0;
};

/// ATE after SE(3) alignment of the associated positions.
AteResult absolute_trajectory_error(const Trajectory& estimate, const Trajectory& groundtruth, double max_dt = 0.02);

struct RelativeErrorResult {
  size_t segments = 0;
  double segment_m = 0;
  double mean_percent = 0;    ///< mean over segments of |t_est_rel - t_gt_rel| / segment length
  double median_percent = 0;
  double rotation_deg_per_m = 0;  ///< mean rotation error per metre of segment
};

/// KITTI-style relative translation error: for every associated start pose i, the first
/// later pose j whose ground-truth path length from i reaches `segment_m`; the error of the
/// relative motion i -> j (translation difference, in the frame of pose i) over the path
/// length. Needs no alignment.
RelativeErrorResult relative_translation_error(const Trajectory& estimate, const Trajectory& groundtruth,
                                               double segment_m, double max_dt = 0.02);

}  // namespace kestrel::stereo_odometry
