// The soak's clearance finding (issue 11), as a regression test without DDS or wall-clock timing.
//
// In the soak (launch/soak_pipeline.yaml) every return leg passed the thin tilted wing plates of
// experiment1's iron structure ("radar", 0.06 m thick, top edge at z = 2.92 m) 0.36-0.89 m away,
// although the planner keeps 1.4 m from what the map holds and the vehicle stayed within 0.12 m of a
// fresh PATH_VALID path: the map did not hold the wing. Seen nearly edge-on from the flight
// altitude, the plate fills part of a 0.1 m voxel and few pixels, so most rays through those voxels
// pass it. With the mapper's defaults the boosted "dynamic clearing" miss (-2.0 log-odds, meant for
// people walking away) erased it in two grazing frames (map saves during the soak: 12, then 3, then
// 0 of the 72 wing voxels within 1 m of the close pass occupied), and a voxel carved down to the
// default clamp (-2.0) needed three hits to come back.
//
// The fix is in the mapper (dynamic clearing with hit memory, docs/mapping.md): the soak runs the
// mapper's default sensor model and dynamic clearing, and this test requires that it does.
//
// This test replays the true poses of such a flight (tests/soak/data/radar_pass_flight.csv, the
// `trajectory.csv` of a 3-minute soak run with the old default mapper settings) through the soak's
// own camera, stereo depth and mapper settings, read from launch/soak_pipeline.yaml, feeds every map
// delta to a planner with the soak planner's resolution and safety radius, and requires the replayed
// positions that are closer than the mission's pass limit to a true obstacle to be blocked in the
// grid as it stands at that frame: on such a map no valid plan can lead the vehicle there.
// Deterministic: same frames, same map. Measured: 6 of 104 open (t 32.1-32.7 s, the first approach
// of the first return leg) with the hit memory, 96 with the previous rule (dynamic_clear_max_hits: 0).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "kestrel/common/error.h"
#include "kestrel/common/parameters.h"
#include "kestrel/dstar_planner/octree_changes.h"
#include "kestrel/dstar_planner/planner.h"
#include "kestrel/octomap_mapper/mapper.h"
#include "kestrel/stereo_depth/stereo_depth.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/world.h"

namespace kestrel::test {
namespace {

const char* const kLaunch = "tests/soak/launch/soak_pipeline.yaml";
const char* const kMission = "tests/soak/launch/soak_mission.yaml";
const char* const kFlight = "tests/soak/data/radar_pass_flight.csv";

// One body pose of the recorded flight: map frame (x forward at take-off, y left, z up), metres,
// yaw about +z in radians; level flight (vehicle_sim has no roll or pitch).
struct FlightSample {
  double t_s;
  Eigen::Isometry3d T_map_body;
};

std::vector<FlightSample> read_flight(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot open the recorded flight");
  std::string line;
  std::getline(in, line);
  if (line != "t_s,x,y,z,yaw_rad") throw InputError(path, "header", "expected 't_s,x,y,z,yaw_rad'", 1);
  std::vector<FlightSample> flight;
  for (int row = 2; std::getline(in, line); ++row) {
    if (line.empty()) continue;
    std::istringstream fields(line);
    double v[5];
    char comma = ',';
    for (int i = 0; i < 5; ++i)
      if (!(fields >> v[i]) || (i < 4 && !(fields >> comma && comma == ',')) || !std::isfinite(v[i]))
        throw InputError(path, "row", "expected 5 finite comma-separated numbers", row);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(v[4], Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    flight.push_back({v[0], T});
  }
  if (flight.size() < 2) throw InputError(path, "rows", "fewer than 2 poses");
  return flight;
}

// The `parameters` of the launch file's component of this type (the soak's actual settings).
Parameters component_parameters(const std::string& launch, const std::string& type) {
  const YAML::Node root = YAML::LoadFile(launch);
  for (const YAML::Node& process : root["processes"])
    for (const YAML::Node& component : process["components"])
      if (component["type"] && component["type"].as<std::string>() == type)
        return Parameters(component["parameters"] ? component["parameters"] : YAML::Node(YAML::NodeType::Map),
                          launch, type);
  throw InputError(launch, "processes", "no component of type " + type);
}

// Distance (m) from p to the nearest obstacle of the world, the ground excluded: the take-off and
// landing heights are the world's and the shuttle's, not a map failure.
double obstacle_clearance(const sim::World& world, const Eigen::Vector3d& p) {
  double d = INFINITY;
  for (const sim::Primitive& prim : world.static_primitives()) d = std::min(d, sim::signed_distance(prim, p));
  return d;
}

TEST(SoakMap, ThinStructuresTheSoakFliesPastStayInThePlannersMap) {
  // $KESTREL_SOAK_FLIGHT: another recorded flight (a soak run's trajectory.csv) to judge mapper
  // settings on, e.g. data/soak_10min_flight.csv; the default is the regression case.
  const char* flight_env = std::getenv("KESTREL_SOAK_FLIGHT");
  const std::string flight_path = flight_env && *flight_env ? flight_env : kFlight;
  if (!std::ifstream(kLaunch) || !std::ifstream(kFlight)) GTEST_SKIP() << "run from the repository root";
  const Parameters camera = component_parameters(kLaunch, "sim_camera");
  const Parameters depth = component_parameters(kLaunch, "stereo_depth");
  const Parameters mapper_params = component_parameters(kLaunch, "octomap_mapper");
  const Parameters planner_params = component_parameters(kLaunch, "dstar_planner");
  const double pass_limit_m = Parameters::from_file(kMission).child("pass").get_double("min_clearance_m", 1.0);

  const sim::World world = sim::World::load(sim::resolve_world_path(camera.get_string("world", "experiment1")));
  const StereoCalibration calib =
      sim::default_sim_calibration(static_cast<int>(camera.get_int("width", 640)),
                                   static_cast<int>(camera.get_int("height", 480)), camera.get_double("fov_deg", 0.0));
  sim::RenderOptions render;
  render.threads = 1;  // one job on the shared machine; the images do not depend on it
  render.max_range = camera.get_double("max_range_m", render.max_range);
  sim::StereoRenderer renderer(world, calib, render);

  // The soak's stereo_depth keys (the component's own defaults for the rest).
  ASSERT_EQ(depth.get_string("method", "sgm"), "sgm") << "this replay mirrors the soak's SGM settings only";
  stereo::StereoDepthOptions depth_options;
  depth_options.disparity.max_disparity = static_cast<int>(depth.get_int("max_disparity", 64));
  depth_options.cloud.max_range_m = depth.get_double("max_range_m", depth_options.cloud.max_range_m);
  depth_options.cloud.pixel_stride = static_cast<int>(depth.get_int("pixel_stride", depth_options.cloud.pixel_stride));
  const stereo::StereoDepth stereo_depth(calib, depth_options);

  // The soak's mapper, built from its launch parameters exactly as the component does; the sensor
  // model and dynamic clearing must be the mapper's defaults (what every other launch file runs).
  for (const char* key : {"prob_hit", "prob_miss", "clamping_min", "clamping_max", "occupancy_threshold",
                          "dynamic_clear_log_odds", "dynamic_clear_core_radius", "dynamic_clear_max_hits",
                          "dynamic_clear_floor_hits"})
    ASSERT_FALSE(mapper_params.has(key)) << kLaunch << " overrides the mapper's " << key
                                         << ": this test checks the mapper's defaults";
  octomap_mapper::MapperOptions mapper_options = octomap_mapper::MapperOptions::from_parameters(mapper_params);
  mapper_options.threads = 1;
  mapper_options.keep_keyframes = false;
  octomap_mapper::Mapper mapper(mapper_options);

  // The planner follows the map delta by delta, as the soak's dstar_planner does over /map/delta.
  planning::PlannerOptions po;
  po.grid.map_resolution = mapper.tree().getResolution();
  po.grid.resolution = planner_params.get_double("resolution", 0.2);
  po.grid.safety_radius = planner_params.get_double("safety_radius", 1.4);
  planning::Planner planner(po);

  // Each pose is checked against the grid as it stands once that pose's frame is in: the plan that
  // led the vehicle there was made on no more than that.
  const std::vector<FlightSample> flight = read_flight(flight_path);
  const Eigen::Matrix3d R_body_optical = sim::R_body_optical();
  size_t close = 0, open = 0;
  double worst = INFINITY;
  for (const FlightSample& s : flight) {
    const sim::StereoFrame frame = renderer.render(s.T_map_body, s.t_s);
    const stereo::StereoDepthOutput out = stereo_depth.process(frame.left, frame.right);
    std::vector<Eigen::Vector3f> points, rays;
    for (const auto& p : out.cloud.points) points.emplace_back(p.x, p.y, p.z);
    for (const auto& r : out.cloud.free_rays) rays.emplace_back(r.x, r.y, r.z);
    Eigen::Isometry3d T_map_optical = s.T_map_body;
    T_map_optical.linear() = s.T_map_body.linear() * R_body_optical;
    const octomap_mapper::InsertResult inserted = mapper.insert(points, rays, T_map_optical, -1);
    std::vector<planning::CellChange> changes;
    for (const auto& r : inserted.delta.records)
      planning::append_node_changes(r.key[0], r.key[1], r.key[2], r.depth, r.log_odds, &changes);
    planner.apply_changes(changes);

    const Eigen::Vector3d p = s.T_map_body.translation();
    const double c = obstacle_clearance(world, p);
    if (c >= pass_limit_m) continue;
    ++close;
    const planning::PlanningGrid& grid = planner.grid();
    const planning::Index3 cell = grid.cell_of(p);
    if (grid.contains(cell) && grid.blocked(grid.id(cell))) continue;
    ++open;
    worst = std::min(worst, c);
    std::printf("open in the planner's grid: (%.2f, %.2f, %.2f) at t %.1f s, %.2f m from a true obstacle\n", p.x(),
                p.y(), p.z(), s.t_s, c);
  }
  std::printf("%zu replayed frames; %zu flown positions closer than %.2f m to a true obstacle, %zu of them open "
              "in the planner's grid (mapper: dynamic_clear_log_odds %.2f, max_hits %d, floor_hits %d, "
              "clamping_min %.4f, prob_miss %.2f)\n",
              flight.size(), close, pass_limit_m, open, mapper_options.dynamic_clear_log_odds,
              mapper_options.dynamic_clear_max_hits, mapper_options.dynamic_clear_floor_hits,
              mapper_options.clamping_min, mapper_options.prob_miss);
  ASSERT_GT(close, 0u) << flight_path << " no longer passes close to an obstacle: the test would check nothing";
  // The recorded 3-minute flight leaves 6 open (see the top), a regression bound; any other flight
  // is judged strictly (data/soak_10min_flight.csv: 19 of 64 open, a known gap, tests/soak/README.md).
  const size_t allowed = flight_env && *flight_env ? 0 : 6;
  EXPECT_LE(open, allowed) << "the map lost obstacles the flight passed within " << worst
                           << " m of: a planner on it routes paths there (safety radius " << po.grid.safety_radius
                           << " m)";
}

}  // namespace
}  // namespace kestrel::test
