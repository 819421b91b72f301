// Offline replay of a recorded soak flight through the soak's own camera, stereo depth, mapper and
// planner grid settings (read from tests/soak/launch/soak_pipeline.yaml): the deterministic proxy of
// the real-time soak's map, shared by soak_map_test (the regression bound) and soak_map_trace (why
// a cell is open). No DDS, no wall clock: same flight, same frames, same map.
//
// Frames: map (REP-103: x forward at take-off, y left, z up), metres; camera points in the left
// optical frame (z forward, x right, y down).
#pragma once

#include <Eigen/Geometry>

#include <limits>
#include <string>
#include <vector>

#include "kestrel/common/parameters.h"
#include "kestrel/dstar_planner/planner.h"
#include "kestrel/octomap_mapper/mapper.h"
#include "kestrel/stereo_depth/stereo_depth.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/world.h"

namespace kestrel::test {

extern const char* const kSoakLaunch;   ///< tests/soak/launch/soak_pipeline.yaml
extern const char* const kSoakMission;  ///< tests/soak/launch/soak_mission.yaml
extern const char* const kSoakFlight;   ///< the recorded 3-minute flight (regression case)

/// One body pose of a recorded flight: map frame, metres; yaw about +z in radians; level flight
/// (vehicle_sim has no roll or pitch).
struct FlightSample {
  double t_s;
  Eigen::Isometry3d T_map_body;
};

/// Reads a soak run's trajectory.csv (`t_s,x,y,z,yaw_rad`). Throws kestrel::InputError naming the
/// file and row on anything else.
std::vector<FlightSample> read_flight(const std::string& path);

/// The `parameters` of the launch file's component of this type (the soak's actual settings).
Parameters component_parameters(const std::string& launch, const std::string& type);

/// Distance (m) from p to the nearest obstacle of the world, the ground excluded: the take-off and
/// landing heights are the world's and the shuttle's, not a map failure.
double obstacle_clearance(const sim::World& world, const Eigen::Vector3d& p);

/// The planner's cell changes of a map delta (pruned nodes expanded), as the soak's dstar_planner
/// derives them from /map/delta.
std::vector<planning::CellChange> cell_changes(const octomap_mapper::OctreeDelta& delta);

/// What one replayed frame produced.
struct ReplayFrame {
  sim::StereoFrame frame;                         ///< rendered pair + true depth
  std::vector<Eigen::Vector3f> points_camera;     ///< stereo points, optical frame, m
  std::vector<Eigen::Vector3f> free_rays_camera;  ///< no-return ray ends, optical frame, m
  Eigen::Isometry3d T_map_optical = Eigen::Isometry3d::Identity();
  octomap_mapper::InsertResult inserted;
};

class SoakReplay {
 public:
  /// Builds camera, SGM depth, mapper (MapperOptions::from_parameters of the launch file's mapper,
  /// one thread, no keyframes) and planner (the launch file's resolution and safety radius).
  /// `mapper_overrides` (a YAML map of MapperOptions keys) is applied on top of the launch
  /// parameters: experiments only (soak_map_trace --set), the test passes none.
  /// `obstacle_hold_s` (finite) replaces the planner's obstacle hold (GridOptions::obstacle_hold_s)
  /// likewise; NaN = the launch file's value or the planner's default.
  explicit SoakReplay(const std::string& launch = kSoakLaunch, const std::string& mission = kSoakMission,
                      const std::string& mapper_overrides = "",
                      double obstacle_hold_s = std::numeric_limits<double>::quiet_NaN());

  /// Renders the flight pose, computes the stereo cloud, inserts it and feeds the map delta to the
  /// planner, as the soak's components do over DDS.
  ReplayFrame step(const FlightSample& sample);

  const sim::World& world() const { return world_; }
  const octomap_mapper::Mapper& mapper() const { return *mapper_; }
  const planning::Planner& planner() const { return *planner_; }
  const Parameters& mapper_parameters() const { return mapper_params_; }
  const StereoCalibration& calibration() const { return calib_; }
  /// The mission's pass limit (pass.min_clearance_m), metres.
  double pass_limit_m() const { return pass_limit_m_; }
  /// True when the planner's grid blocks the planning cell of p (map frame).
  bool blocked(const Eigen::Vector3d& p) const;

 private:
  Parameters mapper_params_;
  double pass_limit_m_ = 1.0;
  sim::World world_;
  StereoCalibration calib_;
  std::unique_ptr<sim::StereoRenderer> renderer_;
  std::unique_ptr<stereo::StereoDepth> depth_;
  std::unique_ptr<octomap_mapper::Mapper> mapper_;
  std::unique_ptr<planning::Planner> planner_;
};

}  // namespace kestrel::test
