// Trajectory accuracy metrics: time/index association, Umeyama alignment, absolute
// (ATE/APE) and relative (RPE) pose errors, KITTI-style segment errors.
//
// Semantics follow the evo package (validated against evo's own result files in the
// unit tests to 1e-6 relative) and the KITTI odometry devkit.
//
// Frames and units: every pose is T_world_body (kestrel::StampedPose), positions in metres,
// time in seconds, angles reported in degrees. `ref` is the ground truth, `est` the estimate.
#pragma once

#include <Eigen/Geometry>
#include <cstddef>
#include <utility>
#include <vector>

#include "kestrel/common/trajectory_io.h"

namespace kestrel::evaluation {

/// Summary statistics of a list of non-negative errors (evo's definitions: population std).
struct ErrorStats {
  double rmse = 0, mean = 0, median = 0, std = 0, min = 0, max = 0, sse = 0;
  size_t count = 0;
};
ErrorStats compute_stats(const std::vector<double>& errors);

enum class Alignment { kNone, kSe3, kSim3 };
enum class DeltaUnit { kMeters, kFrames };

/// "none" | "se3" | "sim3"; "m" | "frames". Throw std::invalid_argument otherwise.
Alignment parse_alignment(const std::string& name);
DeltaUnit parse_delta_unit(const std::string& name);

struct AssociationOptions {
  /// Nearest-stamp association: pairs whose stamps differ by more than this are dropped
  /// (seconds; evo's default for TUM is 0.01 s).
  double max_time_diff = 0.01;
  /// Associate by index (KITTI: no timestamps); both trajectories are cut to the shorter length.
  bool by_index = false;
};

/// Two equally long trajectories with ref[i] and est[i] at (about) the same time.
struct AssociatedTrajectories {
  Trajectory ref;
  Trajectory est;
};

/// For each pose of the shorter trajectory the nearest stamp of the longer one (evo's
/// semantics); order of time is kept. Throws std::invalid_argument if nothing associates.
AssociatedTrajectories associate(const Trajectory& ref, const Trajectory& est, const AssociationOptions& options);

/// p_dst ≈ scale * R * p_src + t.
struct Similarity3 {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double scale = 1.0;
};

/// Least-squares similarity (Umeyama 1991) mapping src points onto dst points. With
/// with_scale=false the scale is fixed to 1 (SE(3)). Needs >= 3 non-collinear points for a
/// unique rotation; throws std::invalid_argument for fewer than 2 points or mismatched sizes.
Similarity3 umeyama_alignment(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                              bool with_scale);
/// Applies the similarity to every pose: position scaled+rotated+translated, orientation rotated.
Trajectory transform_trajectory(const Trajectory& trajectory, const Similarity3& S);

struct ApeResult {
  ErrorStats translation;    ///< metres
  ErrorStats rotation_deg;   ///< angle of R_ref^T R_est, degrees
  Similarity3 alignment;     ///< applied to est
  std::vector<double> translation_errors;
  Trajectory est_aligned;
};
/// `ref` and `est` must be associated (same length).
ApeResult compute_ape(const Trajectory& ref, const Trajectory& est, Alignment alignment);

struct RpeOptions {
  double delta = 10.0;
  DeltaUnit unit = DeltaUnit::kMeters;
  /// false: consecutive pairs (evo default); true: every start pose.
  bool all_pairs = false;
  /// Relative tolerance on the path length for all_pairs with metres (evo: 0.01 * delta... here absolute
  /// tolerance in metres, default 1% of delta when negative).
  double tolerance = -1.0;
};
struct RpeResult {
  ErrorStats translation;   ///< metres
  ErrorStats rotation_deg;  ///< degrees
  std::vector<std::pair<size_t, size_t>> pairs;
};
/// Pairs are chosen along the *estimate's* accumulated path (metres) or by index (frames),
/// exactly as evo: for metres, consecutive mode, index k is a "mark" whenever the path
/// accumulated since the previous mark reaches delta (the first mark is where the path from
/// the start first reaches delta); pairs are consecutive marks.
/// Error per pair: E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j), Q = ref, P = est.
RpeResult compute_rpe(const Trajectory& ref, const Trajectory& est, const RpeOptions& options);

struct KittiSegmentResult {
  double t_err_percent = 0;     ///< mean translational drift, % of segment length
  double r_err_deg_per_m = 0;   ///< mean rotational drift, degrees per metre
  size_t segments = 0;          ///< number of (start, length) segments averaged
};
/// KITTI devkit: starts every `step` frames, lengths 100..800 m (ground-truth path length).
/// segments == 0 when the trajectory is shorter than 100 m.
KittiSegmentResult compute_kitti_segments(const Trajectory& ref, const Trajectory& est, size_t step = 10);

/// Reads a KITTI pose file keeping each 3x3 block exactly as written (as evo does): the
/// shared reader re-orthonormalises KITTI rotations, which moves RPE statistics by ~1e-6
/// relative and breaks a bit-for-bit comparison with evo. Times are the line index.
/// Throws InputError naming file and line for malformed rows.
Trajectory read_kitti_raw(const std::string& path);

/// Reads TUM/EuRoC with kestrel::read_trajectory and KITTI with read_kitti_raw.
Trajectory read_for_evaluation(const std::string& path, TrajectoryFormat format);

/// Path length of the positions (metres).
double path_length(const Trajectory& trajectory);

}  // namespace kestrel::evaluation
