// Closed-loop missions: the simulated vehicle flies the whole pipeline —
// sim camera renders at the true pose -> stereo depth || (stereo VO -> graph SLAM) -> OctoMap ->
// D* Lite -> path follower (on the ESTIMATED pose T_map_base = T_map_odom(SLAM) * T_odom_base(VO))
// -> vehicle. Ground truth is used only for scoring: collisions and clearance against the world's
// exact geometry, ATE of the estimate, and the optimal path length planned on the ground-truth world.
//
// Two modes: lockstep (the simulation waits for the pipeline every frame; deterministic) and
// real time (RunOptions::realtime: the camera renders at its rate on the wall clock while the
// vehicle keeps flying; the pipeline runs on its own threads, stale frames are dropped and the
// controller flies on the latest estimate).
#pragma once

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "kestrel/mission/goal_sequence.h"
#include "kestrel/mission/path_follower.h"
#include "kestrel/mission/vehicle.h"

namespace kestrel::sim {
class World;
}  // namespace kestrel::sim

namespace kestrel::mission {

struct PassCriteria {
  bool reach_goal = true;
  int max_collisions = 0;
  double min_clearance_m = 1.0;  ///< thesis: 1-1.5 m
  int max_via_skipped = 0;       ///< via points the no-progress rule may skip (GoalSequence)
};

/// Graph SLAM in the loop (components/graph_slam): VO keyframes become pose-graph nodes, loop
/// closures correct map->odom, and the mapper re-integrates its keyframes at the corrected poses.
struct SlamSettings {
  bool enabled = true;
  /// VO keyframe distance = SLAM node spacing, m. A node costs one word search over the whole
  /// vocabulary (~80 ms at 640x480 on loop_course), and the vocabulary grows with the scene seen,
  /// not with the node count: 0.5 m nodes (thesis: 0.18-0.54 m) halve SLAM's CPU against 0.25 m
  /// and closed more loops on loop_course (lockstep 17 vs 12, keyframe ATE 0.134 vs 0.138 m).
  double keyframe_translation_m = 0.5;
  double keyframe_rotation_deg = 15.0;   ///< VO keyframe rotation threshold, degrees
  double loop_threshold = 0.11;          ///< Bayes-filter acceptance (GraphSlam filter.accept_threshold)
  int min_inliers = 20;                  ///< PnP inliers to accept a loop
  /// Strongest features a node keeps (GraphSlamOptions::max_node_features; 0 = all). The VO
  /// keeps up to 1000 at 640x480; the word search costs features x vocabulary size. loop_course,
  /// real time: 300 halved the search (91 -> 46 ms a node) and closed 11-22 loops; 200 closed none.
  int max_node_features = 300;
  bool reintegrate_map = true;           ///< rebuild the map from keyframes at the corrected poses
};

/// Real-time mode (RunOptions::realtime) only. Stereo depth and VO take every camera frame; the
/// mapper and planner integrate at a lower rate, as a vehicle's computer would: every SLAM keyframe
/// (its cloud must be in the mapper's keyframe store for re-integration), every loop correction,
/// and otherwise every `map_every_n_frames`-th frame.
struct RealtimeSettings {
  int map_every_n_frames = 4;  ///< 1 = offer every frame to the mapper (it still drops what it cannot keep up with)
  /// Niceness of the SLAM thread (0-19). SLAM corrects drift over seconds and never drops a
  /// keyframe (they queue), so it runs below the stages the vehicle waits for: the renderer
  /// (camera, 0), VO + controller (+2), mapping + planning (+5). At 0 it outranked all but the
  /// camera, and its word search (~50 ms a keyframe, 4 a second) delayed the path.
  int slam_nice = 8;
};

struct MissionSpec {
  std::string name;
  std::string source;          ///< mission file
  std::string world;           ///< world YAML path
  Eigen::Vector3d start = Eigen::Vector3d::Zero();  ///< map, m (default: the world's start)
  double start_yaw = 0.0;      ///< rad
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();   ///< map, m (default: the world's goal)
  double goal_tolerance_m = 0.7;
  /// Intermediate goals flown in order before `goal` (e.g. a loop so SLAM can close it).
  std::vector<Eigen::Vector3d> via;
  VehicleLimits limits;
  FollowerOptions follower;
  Eigen::Vector3d wind_mps = Eigen::Vector3d::Zero();
  double vehicle_radius_m = 0.35;   ///< collision when the body comes closer than this
  double camera_rate_hz = 10.0;
  int image_width = 640;
  int image_height = 480;
  double max_time_s = 120.0;        ///< simulated time budget
  /// GoalSequence's no-progress rule (s; 0 = off): a via point the estimate has not come
  /// 0.5 m closer to for this long is skipped, and on the goal leg the mission ends as stalled.
  double no_progress_timeout_s = 30.0;
  double safety_radius_m = 1.4;     ///< planner clearance
  double map_resolution_m = 0.1;
  double planning_resolution_m = 0.2;
  double max_range_m = 7.0;
  int max_disparity = 96;
  std::string pose_source = "odometry";  ///< "odometry" (estimated) | "ground_truth" (debug only)
  SlamSettings slam;
  RealtimeSettings realtime;
  PassCriteria pass;

  /// The points flown in order: every via point, then the goal (map, m).
  std::vector<Eigen::Vector3d> targets() const;

  /// Throws kestrel::InputError naming the file, line and key.
  static MissionSpec load(const std::string& path);
};

/// Wall-clock milliseconds of one processed camera frame.
struct StageTimes {
  double render_ms = 0, depth_ms = 0, odometry_ms = 0, mapping_ms = 0, planning_ms = 0, control_ms = 0;
  double slam_ms = 0;         ///< graph SLAM (keyframes only; 0 otherwise), after the VO on its thread
  double wait_ms = 0;         ///< real time: image stamp -> the pipeline took the frame
  /// Image stamp -> this stage's output was ready (ms): the per-stage end-to-end latencies.
  /// estimate_done_ms: VO and (on keyframes) SLAM, the pose the controller flies on.
  double depth_done_ms = 0, odometry_done_ms = 0, estimate_done_ms = 0, mapping_done_ms = 0;
  /// Image stamp (start of the exposure = render) -> the path that used the frame was handed to
  /// the follower. Stereo depth runs in parallel with VO + SLAM, so this is less than the sum.
  double end_to_end_ms = 0;
  double pipeline_ms() const { return depth_ms + odometry_ms + mapping_ms + planning_ms + control_ms; }
};

struct SlamStats {
  bool enabled = false;
  int nodes = 0;
  int loops_accepted = 0;
  int loops_rejected = 0;      ///< hypotheses that reached verification and failed it
  int optimizations = 0;       ///< pose-graph optimisations (one per loop edge that passed PnP verification)
  int map_rebuilds = 0;        ///< mapper re-integrations: only after an optimisation that kept its new loop
  double ate_vo_rmse_m = 0;    ///< VO alone (T_odom_base), per frame, as it would have been flown
  double ate_slam_rmse_m = 0;  ///< SLAM-corrected estimate per frame (causal: what was flown)
  double ate_keyframes_rmse_m = 0;  ///< optimised keyframe poses after the final optimisation
  /// Per node, ms (GraphSlam's own NodeStatistics): bag-of-words signature, loop search + Bayes
  /// filter + verification, pose-graph optimisation (nodes that ran one), and the whole step.
  std::vector<double> signature_ms, loop_closure_ms, optimization_ms, total_ms;
};

/// One pipeline stage in real time: frames it finished and the latency image stamp -> its output.
struct StageRecord {
  int frames = 0;
  std::vector<double> latency_ms;
  void add(double ms) {
    ++frames;
    latency_ms.push_back(ms);
  }
};

struct RealtimeStats {
  bool enabled = false;
  double camera_rate_hz = 0;
  int map_every_n_frames = 1;  ///< the mapper/planner rate setting used (RealtimeSettings)
  int frames_expected = 0;     ///< flight time x camera rate
  int frames_rendered = 0;     ///< fewer than expected when one render takes longer than the period
  int frames_processed = 0;    ///< frames that reached the planner (= MissionResult::steps)
  int frames_dropped = 0;      ///< rendered but superseded before a stage that should have taken them
  int camera_dropped = 0;      ///< superseded before the VO took them
  int map_offered = 0;         ///< frames handed to the mapper (keyframes, corrections, every n-th)
  int map_dropped = 0;         ///< offered to the mapper but superseded by a newer one
  /// Real time at the camera rate: the camera delivered >= 95 % of its frames, the VO took
  /// >= 95 % of them, and the mapper/planner took >= 95 % of the frames offered to it. Stereo
  /// depth runs on the frames offered to the mapper only (`depth.frames` = map_offered).
  bool kept_up = false;
  double stale_hover_s = 0;    ///< seconds hovered because the newest estimate was too old
  /// slam: on its own thread, image stamp -> map->odom published (keyframes only).
  StageRecord render, depth, odometry, slam, mapping, planning;
  std::vector<double> slam_process_ms;  ///< GraphSlam::process per keyframe (its own thread), ms
};

struct MissionResult {
  bool reached_goal = false;
  bool passed = false;
  std::string failure;             ///< why it failed (empty when passed)
  int collisions = 0;              ///< steps in collision (entering counts once per contact)
  double min_clearance_m = 1e9;    ///< to obstacles (ground excluded), ground truth
  double min_ground_clearance_m = 1e9;
  double path_length_m = 0;        ///< flown (ground truth)
  double optimal_length_m = 0;     ///< planned on the ground-truth world, same clearance
  double ate_rmse_m = 0;           ///< estimate vs ground truth, map frame, no alignment
  double flight_time_s = 0;        ///< simulated
  int replans = 0;
  int tracking_lost = 0;
  std::vector<StageTimes> steps;
  std::vector<Eigen::Vector3d> true_positions, estimated_positions;  ///< per processed frame, map, m
  std::vector<Eigen::Quaterniond> true_orientations, estimated_orientations;  ///< R_map_base per frame
  std::vector<double> times;
  std::vector<Eigen::Vector3d> last_path;
  /// Per via point and the goal (last): reached / skipped / stalled, decided on the estimate
  /// (GoalSequence); the goal is reached on the true position.
  std::vector<TargetOutcome> targets;
  std::string stall_reason;        ///< GoalSequence::describe_problem() when a target was skipped or stalled
  double wall_time_s = 0;
  double cpu_time_s = 0;
  double peak_rss_mb = 0;
  SlamStats slam;
  RealtimeStats realtime;
  nlohmann::json to_json(const MissionSpec& spec) const;
};

struct RunOptions {
  std::string out_dir;   ///< report.json, trajectories, map.bt, map.png, timing.png
  bool quiet = false;
  /// Real-time mode: the camera renders at `realtime_rate_hz` (0 = the mission's rate) on the
  /// wall clock; simulated time = wall time.
  bool realtime = false;
  double realtime_rate_hz = 0;
};

/// Runs the mission to the goal or the time budget (simulated seconds; wall seconds in real time).
MissionResult run_mission(const MissionSpec& spec, const RunOptions& options);

/// The mission's executive: spec.via then spec.goal, with the spec's tolerance and no-progress rule.
GoalSequence make_goal_sequence(const MissionSpec& spec);

/// Why `r` fails the spec's pass criteria ("" = passed), from reached_goal, targets / stall_reason,
/// collisions and min_clearance_m; `final_true_position` (map, m) goes into a stall's message.
std::string judge(const MissionSpec& spec, const MissionResult& r, const Eigen::Vector3d& final_true_position);

/// The reference for `path_length_m`: length (m) of the mission planner's path on the exact
/// ground-truth world (same resolution and safety radius), from spec.start through spec.via to
/// spec.goal, leg by leg; 0 when a leg cannot be planned. Takes seconds on a large world.
double optimal_path_length(const sim::World& world, const MissionSpec& spec);

}  // namespace kestrel::mission
