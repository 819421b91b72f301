// Closed-loop missions: the simulated vehicle flies the whole pipeline in lockstep —
// sim camera renders at the true pose -> stereo depth -> stereo VO -> OctoMap -> D* Lite ->
// path follower (on the ESTIMATED pose) -> vehicle. Ground truth is used only for scoring:
// collisions and clearance against the world's exact geometry, ATE of the estimate, and the
// optimal path length planned on the ground-truth world.
#pragma once

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "kestrel/mission/path_follower.h"
#include "kestrel/mission/vehicle.h"

namespace kestrel::mission {

struct PassCriteria {
  bool reach_goal = true;
  int max_collisions = 0;
  double min_clearance_m = 1.0;  ///< thesis: 1-1.5 m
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
  double safety_radius_m = 1.4;     ///< planner clearance
  double map_resolution_m = 0.1;
  double planning_resolution_m = 0.2;
  double max_range_m = 7.0;
  int max_disparity = 96;
  std::string pose_source = "odometry";  ///< "odometry" (estimated) | "ground_truth" (debug only)
  PassCriteria pass;

  /// Throws kestrel::InputError naming the file, line and key.
  static MissionSpec load(const std::string& path);
};

struct StageTimes {
  double render_ms = 0, depth_ms = 0, odometry_ms = 0, mapping_ms = 0, planning_ms = 0, control_ms = 0;
  double pipeline_ms() const { return depth_ms + odometry_ms + mapping_ms + planning_ms + control_ms; }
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
  std::vector<Eigen::Vector3d> true_positions, estimated_positions;
  std::vector<double> times;
  std::vector<Eigen::Vector3d> last_path;
  double wall_time_s = 0;
  double cpu_time_s = 0;
  double peak_rss_mb = 0;
  nlohmann::json to_json(const MissionSpec& spec) const;
};

struct RunOptions {
  std::string out_dir;   ///< report.json, trajectories, map.bt, map.png, timing.png
  bool quiet = false;
};

/// Runs the mission to the goal, a collision-free timeout, or the time budget.
MissionResult run_mission(const MissionSpec& spec, const RunOptions& options);

}  // namespace kestrel::mission
