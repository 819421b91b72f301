// kestrel_ground: the ground-station web server (HTTP + WebSocket), no DDS inside.
//
// Serves the single-page app in Options::web_root and pushes the vehicle's state to every
// connected browser. A data source (the DDS adapter, or `kestrel ground --demo`) calls the
// publish_* methods from any thread; the server keeps the latest state so a browser that
// connects late receives a full snapshot (all voxels, trajectory, paths, goal, tables) and then
// only changes. Browsers send goals back ("set goal x,y,z"), delivered to the goal callback.
//
// Frames/units: everything is in the `map` frame (REP-103: x forward/east, y left/north, z up),
// metres; times are seconds. The page draws z up.
//
// Wire protocol (documented in docs/ground.md):
//  * JSON text frames  server -> browser: hello, reset, pose, trajectory, path, goal, stats, planner
//  * binary frames     server -> browser: voxel full set / delta (little-endian float32)
//  * JSON text frames  browser -> server: {"type":"set_goal","x":..,"y":..,"z":..}
//  * HTTP GET: static files, /api/goals (goals received so far), /api/state (counters)
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace kestrel::ground {

struct Vec3 {
  double x = 0, y = 0, z = 0;
};

struct Pose {
  double t = 0;                                   ///< Seconds (any epoch; must not go backwards within a run).
  Vec3 position;                                  ///< base_link origin in map, m.
  std::array<double, 4> orientation{0, 0, 0, 1};  ///< Quaternion x, y, z, w (map <- base_link).
};

struct Options {
  uint16_t port = 8080;                   ///< TCP port; 0 picks a free one (see GroundServer::port()).
  std::string bind_address = "0.0.0.0";  ///< "127.0.0.1" to serve only this machine.
  std::string web_root;                   ///< Folder with index.html and dist/app.js. Required.
  std::string name = "Kestrel ground station";
  size_t max_trajectory_points = 20000;   ///< Oldest points are dropped beyond this.
  double trajectory_min_step_m = 0.05;    ///< A pose closer than this to the last point is not appended.
  /// A browser whose unsent data exceeds this is skipped for droppable messages (pose, tables) and
  /// receives a fresh full voxel snapshot once it has caught up, instead of an ever-growing queue.
  size_t max_buffered_bytes = 8u << 20;
};

struct GoalRequest {
  double x = 0, y = 0, z = 0;  ///< map frame, m.
  double received_unix_s = 0;
};

/// Counters for tests and /api/state.
struct ServerState {
  size_t voxels = 0;
  double voxel_size = 0;
  size_t trajectory_points = 0;
  size_t raw_path_points = 0;
  size_t smoothed_path_points = 0;
  size_t clients = 0;
  uint64_t generation = 0;  ///< Incremented by reset().
  uint64_t messages_sent = 0;
};

class GroundServer {
 public:
  using GoalCallback = std::function<void(double x, double y, double z)>;

  explicit GroundServer(Options options);
  ~GroundServer();  ///< stop()
  GroundServer(const GroundServer&) = delete;
  GroundServer& operator=(const GroundServer&) = delete;

  /// Binds and starts the server thread. Throws std::runtime_error when the port is taken and
  /// kestrel::InputError when web_root has no index.html.
  void start();
  /// Graceful shutdown: stop accepting, close every connection (going away), let the event
  /// loop return, join the thread. Idempotent; also called by the destructor.
  void stop();
  bool running() const;
  uint16_t port() const;  ///< The bound port (useful with Options::port = 0).

  /// Replaces the occupied voxel set (centres in map, m; `voxel_size` = edge length, m). The
  /// server diffs against the previous set and sends browsers only the change. A different
  /// voxel_size replaces everything.
  void publish_voxels(const std::vector<std::array<float, 3>>& occupied_centres, double voxel_size);
  /// Incremental form when the source already knows the change.
  void publish_voxel_delta(const std::vector<std::array<float, 3>>& added,
                           const std::vector<std::array<float, 3>>& removed, double voxel_size);
  /// Vehicle pose; also appended to the trajectory (see Options::trajectory_min_step_m).
  /// A time earlier than the previous pose means the source restarted: reset() is implied.
  void publish_pose(const Pose& pose);
  /// Planner output: raw (grid) path and smoothed path, map frame, m. Either may be empty.
  void publish_path(const std::vector<Vec3>& raw, const std::vector<Vec3>& smoothed);
  /// The goal the planner is working towards.
  void publish_goal(const Vec3& goal);
  /// Component health/timing table, e.g. [{"name":"vo","rate_hz":20,"latency_ms":12,"status":"ok"}].
  void publish_stats(const nlohmann::json& components);
  /// Planner status object, e.g. {"state":"planning","path_length_m":12.3,"replans":4}.
  void publish_planner_status(const nlohmann::json& status);
  /// The data source restarted: clear all state and tell browsers to clear theirs.
  void reset();

  /// Called on the server thread for each valid goal a browser sends (keep it short).
  void set_goal_callback(GoalCallback callback);
  std::vector<GoalRequest> received_goals() const;
  ServerState state() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kestrel::ground
