// Graph SLAM back-end with appearance-based loop closure (thesis section 4.2).
//
// Input: keyframes from a stereo VO front end (pose T_odom_base, covariance of the motion since
// the previous keyframe, descriptors, left-image keypoints and their 3D positions in the left
// camera optical frame). Pure library: no DDS; one GraphSlam::process(keyframe) per keyframe.
//
// Frames: map -> odom -> base_link -> camera_left_optical_frame (REP-103/105). All poses T_a_b
// map b coordinates into a; metres, radians, seconds.
//
// Pipeline per keyframe: node + odometry edge -> (if enough features) quantise descriptors in
// the incremental vocabulary -> tf-idf similarity against past signatures -> Bayes filter ->
// if the best posterior passes: RANSAC PnP between the candidate's 3D points and the current
// keypoints -> loop edge -> Ceres pose-graph optimisation -> map->odom correction.
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "kestrel/graph_slam/loop_closure.h"
#include "kestrel/graph_slam/loop_consistency.h"
#include "kestrel/graph_slam/pose_graph.h"
#include "kestrel/graph_slam/vocabulary.h"

namespace kestrel::graph_slam {

/// Rectified left camera, pixels.
struct CameraIntrinsics {
  double fx = 500, fy = 500, cx = 320, cy = 240;
};

/// T_base_camera for a forward-looking optical frame (z forward, x right, y down) on a body
/// with x forward, y left, z up.
Eigen::Isometry3d default_base_to_camera();

struct Keyframe {
  int64_t id = -1;       ///< front-end frame id (informative)
  double stamp = 0;      ///< seconds
  Eigen::Isometry3d T_odom_base = Eigen::Isometry3d::Identity();
  /// Covariance of the motion since the previous keyframe over (x, y, z, rotX, rotY, rotZ) in
  /// the previous base frame [m^2, rad^2]. All zeros = use GraphSlamOptions' default sigmas.
  Matrix6d covariance = Matrix6d::Zero();
  cv::Mat descriptors;                    ///< one row per keypoint: CV_32F (L2) or CV_8U (Hamming)
  std::vector<cv::KeyPoint> keypoints;    ///< left rectified image, pixels
  std::vector<cv::Point3f> points_camera; ///< per keypoint, left camera optical frame, metres; NaN = no depth
  double keypoint_ms = 0;                 ///< front-end timing, copied into the statistics
  double descriptor_ms = 0;
};

struct VerifierOptions {
  int min_correspondences = 15;   ///< unique shared words needed before RANSAC
  int min_inliers = 20;           ///< PnP inliers to accept a loop
  double reprojection_px = 3.0;   ///< RANSAC inlier threshold
  int ransac_iterations = 200;
  double max_depth_m = 15.0;      ///< 3D points further away are ignored (stereo depth degrades as z^2)
  /// Loop covariance = covariance_scale * var * (J^T J)^-1 of the PnP solution, var = inlier
  /// reprojection variance floored at min_pixel_sigma^2, plus the loop_sigma_* floor below.
  double min_pixel_sigma = 1.0;   ///< px
  double covariance_scale = 4.0;
};

struct GraphSlamOptions {
  CameraIntrinsics camera;
  Eigen::Isometry3d T_base_camera = default_base_to_camera();
  VocabularyOptions vocabulary;
  LoopFilterOptions filter;
  VerifierOptions verifier;
  /// Pre-insertion test of each PnP-verified loop against the graph (loop_consistency.h).
  ConsistencyGateOptions consistency;
  OptimizerOptions optimizer;
  /// Adaptive dictionary threshold (thesis: 30..70): an image enters the dictionary when it has
  /// at least clamp(adaptive_fraction * median feature count of the last 50 keyframes, lo, hi).
  int min_features_lo = 30;
  int min_features_hi = 70;
  double adaptive_fraction = 0.3;
  /// Default odometry sigmas when a keyframe carries no covariance.
  double odom_sigma_translation = 0.05;  ///< m
  double odom_sigma_rotation = 0.01;     ///< rad
  /// Floor added to the PnP-derived loop covariance (diagonal sigmas).
  double loop_sigma_translation = 0.02;  ///< m
  double loop_sigma_rotation = 0.005;    ///< rad
  bool optimize_on_loop = true;          ///< incremental optimisation after each accepted loop
  bool keep_descriptors = false;         ///< keep raw descriptors per node (memory!); word ids are always kept
  /// A node keeps only its strongest features (by detector response; 0 = all). The word search
  /// costs features x vocabulary, and the vocabulary grows with the features stored, so the cost
  /// per node grows with the square of this number; loop verification needs only tens of them.
  size_t max_node_features = 0;
};

/// Where a loop hypothesis that the Bayes filter accepted ended up.
enum class LoopOutcome : uint8_t {
  kRejectedByGeometry = 0,     ///< too few shared words with depth, PnP failed or too few inliers
  kRejectedByConsistency = 1,  ///< PnP passed, but the transform contradicts the graph (never inserted)
  kAccepted = 2,               ///< inserted into the graph and still active after its optimisation
  kSwitchedOff = 3,            ///< inserted, then switched off by the back end's chi2 gate
};
const char* to_string(LoopOutcome outcome);

/// A loop hypothesis that reached verification (accepted or not) or failed the filter.
struct LoopClosureEvent {
  int query_node = -1;
  int candidate_node = -1;
  double posterior = 0;
  int correspondences = 0;
  int inliers = 0;
  bool accepted = false;  ///< outcome == kAccepted
  LoopOutcome outcome = LoopOutcome::kRejectedByGeometry;
  std::string reason;  ///< "accepted", or why it was rejected
  Eigen::Isometry3d T_candidate_query = Eigen::Isometry3d::Identity();  ///< base frames
  /// Consistency gate (PnP-verified hypotheses only): Mahalanobis distance squared of the PnP
  /// transform from the graph's prediction; NaN when not evaluated (geometry failed, gate off, or
  /// the nodes are not connected in the graph, e.g. the first loop to a loaded map).
  double consistency_chi2 = std::numeric_limits<double>::quiet_NaN();
  int consistency_path_edges = 0;  ///< edges on the graph path that gave the prediction
  int edge = -1;                   ///< index of the loop edge in graph() once inserted, else -1
  /// 1-sigma translation uncertainty (m) of the prediction: sqrt of the trace of its covariance.
  double prediction_sigma_m = std::numeric_limits<double>::quiet_NaN();
};

/// Loop hypotheses by outcome (all events since construction or load).
struct LoopCounts {
  size_t hypotheses = 0;  ///< reached verification (the Bayes filter accepted them)
  size_t rejected_by_geometry = 0, rejected_by_consistency = 0, accepted = 0, switched_off = 0;
};

/// Per-node timings (ms) and counters, thesis Figs 4.10 / 6.8.
struct NodeStatistics {
  int node = -1;
  double stamp = 0;
  int features = 0;
  bool in_dictionary = false;
  size_t vocabulary_size = 0;
  double keypoint_ms = 0, descriptor_ms = 0, signature_ms = 0, loop_closure_ms = 0, optimization_ms = 0,
         total_ms = 0;
  int loop_candidate = -1;
  double posterior = 0;
  bool loop_accepted = false;
  int loop_outcome = -1;  ///< LoopOutcome of this node's verified hypothesis as an int, -1 = none
};

struct SlamOutput {
  int node = -1;
  bool in_dictionary = false;
  std::optional<LoopClosureEvent> loop;  ///< the verified hypothesis of this step, if any reached verification
  bool optimized = false;
  bool localized = true;                 ///< false in a new session until the first loop to the loaded map
  Eigen::Isometry3d T_map_odom = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_map_base = Eigen::Isometry3d::Identity();
  NodeStatistics stats;
};

struct Node {
  int64_t frame_id = -1;
  double stamp = 0;
  int session = 0;
  Eigen::Isometry3d T_odom_base = Eigen::Isometry3d::Identity();
  int signature = -1;  ///< -1 = not in the dictionary
  std::vector<int> word_ids;
  std::vector<cv::Point2f> keypoints;
  std::vector<cv::Point3f> points_camera;
  cv::Mat descriptors;  ///< empty unless keep_descriptors
};

class GraphSlam {
 public:
  explicit GraphSlam(GraphSlamOptions options = {});
  ~GraphSlam();
  GraphSlam(GraphSlam&&) noexcept;
  GraphSlam& operator=(GraphSlam&&) noexcept;

  /// Throws kestrel::InputError (source "keyframe") for NaN poses, mismatched sizes, bad types.
  SlamOutput process(const Keyframe& keyframe);
  /// Full optimisation on demand.
  OptimizationSummary optimize();

  size_t num_nodes() const;
  size_t num_signatures() const;
  const Node& node(int index) const;
  const PoseGraph& graph() const;
  /// Optimised T_map_base of every node.
  std::vector<Eigen::Isometry3d> poses() const;
  Eigen::Isometry3d T_map_odom() const;
  bool localized() const;
  const std::vector<LoopClosureEvent>& loop_events() const;  ///< all verified hypotheses
  LoopCounts loop_counts() const;
  const std::vector<NodeStatistics>& statistics() const;
  const IncrementalVocabulary& vocabulary() const;
  const GraphSlamOptions& options() const;
  /// Approximate bytes held per node and in total (vocabulary, index, nodes, graph).
  size_t memory_bytes() const;

  void write_statistics_csv(const std::string& path) const;

  /// Versioned binary map: magic "KSLAMMAP", version, payload size, payload, FNV-1a-64 checksum.
  void save(const std::string& path) const;
  /// Loads a map saved by save(); the next keyframe starts a new session whose odom frame is
  /// unknown until a loop closure against the loaded nodes relocalises it (SlamOutput::localized).
  /// Throws InputError for missing, truncated, corrupted or wrong-version files.
  static GraphSlam load(const std::string& path, GraphSlamOptions options = {});

 private:
  SlamOutput process_validated(const Keyframe& keyframe);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Parses a statistics CSV written by write_statistics_csv (for `kestrel plot slam-stats`).
std::vector<NodeStatistics> read_statistics_csv(const std::string& path);
/// Stacked timing plot per node (PNG via OpenCV); throws InputError if it cannot be written.
void plot_statistics(const std::vector<NodeStatistics>& stats, const std::string& png_path);

}  // namespace kestrel::graph_slam
