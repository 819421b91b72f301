#include "soak_replay.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "kestrel/common/error.h"
#include "kestrel/dstar_planner/octree_changes.h"

namespace kestrel::test {

const char* const kSoakLaunch = "tests/soak/launch/soak_pipeline.yaml";
const char* const kSoakMission = "tests/soak/launch/soak_mission.yaml";
const char* const kSoakFlight = "tests/soak/data/radar_pass_flight.csv";

namespace {

YAML::Node component_node(const std::string& launch, const std::string& type) {
  const YAML::Node root = YAML::LoadFile(launch);
  for (const YAML::Node& process : root["processes"])
    for (const YAML::Node& component : process["components"])
      if (component["type"] && component["type"].as<std::string>() == type)
        return component["parameters"] ? YAML::Clone(component["parameters"]) : YAML::Node(YAML::NodeType::Map);
  throw InputError(launch, "processes", "no component of type " + type);
}

}  // namespace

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

Parameters component_parameters(const std::string& launch, const std::string& type) {
  return Parameters(component_node(launch, type), launch, type);
}

double obstacle_clearance(const sim::World& world, const Eigen::Vector3d& p) {
  double d = INFINITY;
  for (const sim::Primitive& prim : world.static_primitives()) d = std::min(d, sim::signed_distance(prim, p));
  return d;
}

std::vector<planning::CellChange> cell_changes(const octomap_mapper::OctreeDelta& delta) {
  std::vector<planning::CellChange> changes;
  for (const auto& r : delta.records)
    planning::append_node_changes(r.key[0], r.key[1], r.key[2], r.depth, r.log_odds, &changes);
  return changes;
}

SoakReplay::SoakReplay(const std::string& launch, const std::string& mission, const std::string& mapper_overrides,
                       double obstacle_hold_s) {
  const Parameters camera = component_parameters(launch, "sim_camera");
  const Parameters depth = component_parameters(launch, "stereo_depth");
  const Parameters planner_params = component_parameters(launch, "dstar_planner");
  YAML::Node mapper_node = component_node(launch, "octomap_mapper");
  if (!mapper_overrides.empty()) {
    const YAML::Node overrides = YAML::Load(mapper_overrides);
    if (!overrides.IsMap()) throw InputError("mapper overrides", "", "expected a YAML map of mapper keys");
    for (const auto& kv : overrides) mapper_node[kv.first.as<std::string>()] = kv.second;
  }
  mapper_params_ = Parameters(mapper_node, launch, "octomap_mapper");
  pass_limit_m_ = Parameters::from_file(mission).child("pass").get_double("min_clearance_m", 1.0);

  world_ = sim::World::load(sim::resolve_world_path(camera.get_string("world", "experiment1")));
  calib_ = sim::default_sim_calibration(static_cast<int>(camera.get_int("width", 640)),
                                        static_cast<int>(camera.get_int("height", 480)),
                                        camera.get_double("fov_deg", 0.0));
  sim::RenderOptions render;
  render.threads = 1;  // one job on the shared machine; the images do not depend on it
  render.max_range = camera.get_double("max_range_m", render.max_range);
  renderer_ = std::make_unique<sim::StereoRenderer>(world_, calib_, render);

  // The soak's stereo_depth keys (the component's own defaults for the rest).
  if (depth.get_string("method", "sgm") != "sgm")
    throw InputError(launch, "stereo_depth.method", "this replay mirrors the soak's SGM settings only");
  stereo::StereoDepthOptions depth_options;
  depth_options.disparity.max_disparity = static_cast<int>(depth.get_int("max_disparity", 64));
  depth_options.cloud.max_range_m = depth.get_double("max_range_m", depth_options.cloud.max_range_m);
  depth_options.cloud.pixel_stride = static_cast<int>(depth.get_int("pixel_stride", depth_options.cloud.pixel_stride));
  depth_ = std::make_unique<stereo::StereoDepth>(calib_, depth_options);

  octomap_mapper::MapperOptions mapper_options = octomap_mapper::MapperOptions::from_parameters(mapper_params_);
  mapper_options.threads = 1;
  mapper_options.keep_keyframes = false;
  mapper_ = std::make_unique<octomap_mapper::Mapper>(mapper_options);

  // The planner follows the map delta by delta, as the soak's dstar_planner does over /map/delta.
  planning::PlannerOptions po;
  po.grid.map_resolution = mapper_->tree().getResolution();
  po.grid.resolution = planner_params.get_double("resolution", 0.2);
  po.grid.safety_radius = planner_params.get_double("safety_radius", 1.4);
  po.grid.obstacle_hold_s = std::isfinite(obstacle_hold_s)
                                ? obstacle_hold_s
                                : planner_params.get_double("obstacle_hold_s", po.grid.obstacle_hold_s);
  planner_ = std::make_unique<planning::Planner>(po);
}

ReplayFrame SoakReplay::step(const FlightSample& s) {
  ReplayFrame f;
  f.frame = renderer_->render(s.T_map_body, s.t_s);
  const stereo::StereoDepthOutput out = depth_->process(f.frame.left, f.frame.right);
  for (const auto& p : out.cloud.points) f.points_camera.emplace_back(p.x, p.y, p.z);
  for (const auto& r : out.cloud.free_rays) f.free_rays_camera.emplace_back(r.x, r.y, r.z);
  f.T_map_optical = s.T_map_body;
  f.T_map_optical.linear() = s.T_map_body.linear() * sim::R_body_optical();
  f.inserted = mapper_->insert(f.points_camera, f.free_rays_camera, f.T_map_optical, -1);
  planner_->apply_changes(cell_changes(f.inserted.delta), s.t_s);  // the delta's stamp is the newest cloud's
  return f;
}

bool SoakReplay::blocked(const Eigen::Vector3d& p) const {
  const planning::PlanningGrid& grid = planner_->grid();
  const planning::Index3 cell = grid.cell_of(p);
  return grid.contains(cell) && grid.blocked(grid.id(cell));
}

}  // namespace kestrel::test
