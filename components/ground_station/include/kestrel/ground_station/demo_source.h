// A synthetic data source for `kestrel ground --demo`: a procedural world (hilly ground,
// pillars, walls) that the vehicle discovers as it flies, a grid A* planner with line-of-sight
// shortcutting and Chaikin smoothing on the discovered map, and a vehicle that follows the
// smoothed path. It exists so the web UI can be exercised without DDS; it is not a simulator
// of the real stack.
#pragma once

#include <array>
#include <cstdint>
#include <mutex>
#include <optional>
#include <vector>

#include "kestrel/ground_station/ground_server.h"

namespace kestrel::ground {

struct DemoOptions {
  double world_size_m = 40;   ///< Square world [-size/2, size/2]^2, map frame.
  double voxel_size_m = 0.25;
  double sensing_radius_m = 7;
  double flight_altitude_m = 1.5;
  double speed_mps = 2.0;
  double replan_period_s = 0.5;
  uint32_t seed = 1;          ///< Obstacle layout.
};

class DemoSource {
 public:
  explicit DemoSource(DemoOptions options = {});
  /// Advances the simulation by dt seconds and publishes the changes to `server`.
  void step(double dt, GroundServer& server);
  /// Goal from a browser (thread-safe). Coordinates outside the world are clamped. The vehicle
  /// hovers at a browser goal until the next one (the automatic corner tour stops).
  void set_goal(double x, double y, double z);
  size_t world_voxels() const { return world_.size(); }
  size_t discovered_voxels() const { return discovered_count_; }
  Vec3 position() const { return position_; }

 private:
  struct PlanResult {
    std::vector<Vec3> raw, smoothed;
    bool ok = false;
    double ms = 0;
  };
  void build_world();
  size_t discover(std::vector<std::array<float, 3>>* added);
  PlanResult plan(const Vec3& from, const Vec3& to) const;
  bool blocked(int ix, int iy) const;
  bool line_of_sight(int x0, int y0, int x1, int y1) const;
  int cell(double v) const;
  double centre(int i) const;

  DemoOptions opt_;
  int n_ = 0;  // grid cells per side
  std::vector<std::array<float, 3>> world_;
  std::vector<std::vector<uint32_t>> buckets_;  // 2D bucket (1 grid cell) -> world voxel indices
  std::vector<uint8_t> discovered_;             // per world voxel
  std::vector<uint8_t> blocked_;                // per grid cell at flight altitude (inflated)
  size_t discovered_count_ = 0;
  double t_ = 0, since_plan_ = 1e9, since_stats_ = 1e9;
  Vec3 position_;
  double yaw_ = 0;
  std::vector<Vec3> route_;  // smoothed path being followed
  size_t route_index_ = 0;
  Vec3 goal_;
  size_t demo_goal_index_ = 0;
  bool goal_changed_ = true;
  bool user_goal_ = false;  // a browser goal: hover there instead of continuing the tour
  uint64_t replans_ = 0;
  double last_plan_ms_ = 0, last_map_ms_ = 0;
  bool path_ok_ = false;
  mutable std::mutex goal_mutex_;
  std::optional<Vec3> pending_goal_;
};

}  // namespace kestrel::ground
