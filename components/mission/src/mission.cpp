#include "kestrel/mission/mission.h"

#include <sys/resource.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/common/parameters.h"
#include "kestrel/common/progress.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/dstar_planner/octree_changes.h"
#include "kestrel/dstar_planner/planner.h"
#include "kestrel/octomap_mapper/map_render.h"
#include "kestrel/octomap_mapper/mapper.h"
#include "kestrel/stereo_depth/stereo_depth.h"
#include "kestrel/stereo_odometry/stereo_odometry.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/world.h"

namespace kestrel::mission {

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

Eigen::Vector3d read_vec3(const Parameters& p, const std::string& key, const Eigen::Vector3d& fallback) {
  if (!p.has(key)) {
    p.get_doubles(key, {});
    return fallback;
  }
  const auto v = p.get_doubles(key, {}, 3);
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

// Map-resolution cell changes from an octree delta (the planner library expands pruned nodes).
void append_changes(const octomap_mapper::OctreeDelta& delta, std::vector<planning::CellChange>* out) {
  for (const auto& r : delta.records)
    planning::append_node_changes(r.key[0], r.key[1], r.key[2], r.depth, r.log_odds, out);
}

// The ground is known to be solid everywhere (also where the camera has not looked yet).
std::vector<planning::CellChange> ground_slab(const sim::World& world, double resolution, double margin) {
  std::vector<planning::CellChange> out;
  const Eigen::AlignedBox3d b = world.bounds();
  const double z = world.ground_height() - 0.5 * resolution;
  for (double x = b.min().x() - margin; x <= b.max().x() + margin; x += resolution)
    for (double y = b.min().y() - margin; y <= b.max().y() + margin; y += resolution)
      out.push_back(planning::CellChange::from_point(Eigen::Vector3d(x, y, z), resolution, 1.0f));
  return out;
}

// Ground-truth occupancy of the static world at the map resolution.
std::vector<planning::CellChange> ground_truth_cells(const sim::World& world, double resolution) {
  std::vector<planning::CellChange> out;
  const Eigen::AlignedBox3d b = world.bounds();
  for (double x = b.min().x(); x <= b.max().x(); x += resolution)
    for (double y = b.min().y(); y <= b.max().y(); y += resolution)
      for (double z = world.ground_height() + 0.5 * resolution; z <= b.max().z() + resolution; z += resolution) {
        const Eigen::Vector3d p(x, y, z);
        if (world.occupied(p, 0.0) || world.distance_to_nearest_surface(p, 0.0) < 0.5 * resolution)
          out.push_back(planning::CellChange::from_point(p, resolution, 1.0f));
      }
  return out;
}

double path_length(const std::vector<Eigen::Vector3d>& path) {
  double l = 0;
  for (size_t i = 1; i < path.size(); ++i) l += (path[i] - path[i - 1]).norm();
  return l;
}

// Distance from p to the nearest obstacle at time t, the ground excluded.
double obstacle_clearance(const sim::World& world, const Eigen::Vector3d& p, double t) {
  double d = 1e9;
  for (const auto& prim : world.primitives_at(t)) d = std::min(d, sim::signed_distance(prim, p));
  return d;
}

planning::PlannerOptions planner_options(const MissionSpec& spec) {
  planning::PlannerOptions po;
  po.grid.map_resolution = spec.map_resolution_m;
  po.grid.resolution = spec.planning_resolution_m;
  po.grid.safety_radius = spec.safety_radius_m;
  po.grid.unknown_cost = 0.0;
  return po;
}

void draw_timing_plot(const std::vector<StageTimes>& steps, const std::string& path) {
  const int w = 960, h = 420, margin = 50;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  if (steps.empty()) {
    cv::imwrite(path, img);
    return;
  }
  double max_ms = 1;
  for (const auto& s : steps) max_ms = std::max(max_ms, s.pipeline_ms());
  struct Series {
    const char* name;
    cv::Scalar color;
    double (*get)(const StageTimes&);
  };
  const Series series[] = {
      {"stereo depth", cv::Scalar(200, 80, 0), [](const StageTimes& s) { return s.depth_ms; }},
      {"odometry", cv::Scalar(0, 150, 0), [](const StageTimes& s) { return s.odometry_ms; }},
      {"mapping", cv::Scalar(0, 0, 220), [](const StageTimes& s) { return s.mapping_ms; }},
      {"planning", cv::Scalar(160, 0, 160), [](const StageTimes& s) { return s.planning_ms; }},
      {"total", cv::Scalar(0, 0, 0), [](const StageTimes& s) { return s.pipeline_ms(); }},
  };
  auto X = [&](size_t i) { return margin + static_cast<int>((w - 2 * margin) * i / std::max<size_t>(1, steps.size() - 1)); };
  auto Y = [&](double ms) { return h - margin - static_cast<int>((h - 2 * margin) * ms / max_ms); };
  cv::rectangle(img, {margin, margin}, {w - margin, h - margin}, cv::Scalar(180, 180, 180));
  int legend_y = margin + 15;
  for (const auto& s : series) {
    std::vector<cv::Point> pts;
    for (size_t i = 0; i < steps.size(); ++i) pts.emplace_back(X(i), Y(s.get(steps[i])));
    cv::polylines(img, pts, false, s.color, 1, cv::LINE_AA);
    cv::putText(img, s.name, {w - margin - 150, legend_y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, s.color, 1, cv::LINE_AA);
    legend_y += 16;
  }
  cv::putText(img, "ms per frame (max " + std::to_string(static_cast<int>(max_ms)) + ")", {margin, margin - 12},
              cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(img, "frame", {w / 2, h - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::imwrite(path, img);
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
}

}  // namespace

MissionSpec MissionSpec::load(const std::string& path) {
  const Parameters p = Parameters::from_file(path);
  MissionSpec s;
  s.source = path;
  s.name = p.get_string("name", std::filesystem::path(path).stem().string());
  p.get_string("description", "");
  if (!p.has("world")) p.fail("world", "missing: a mission names its world file");
  s.world = p.get_string("world", "");
  if (!std::filesystem::exists(s.world)) {
    const auto rel = std::filesystem::path(path).parent_path() / s.world;
    if (std::filesystem::exists(rel)) s.world = rel.string();
    else p.fail("world", "world file '" + s.world + "' not found");
  }
  const sim::World world = sim::World::load(s.world);
  s.start = read_vec3(p, "start", world.start());
  s.start_yaw = p.get_double("start_yaw_deg", world.start_yaw() * 180.0 / M_PI, -360, 360) * M_PI / 180.0;
  s.goal = read_vec3(p, "goal", world.goal());
  s.goal_tolerance_m = p.get_double("goal_tolerance_m", s.goal_tolerance_m, 0.05, 10);
  const YAML::Node via = p.raw("via");
  if (via) {
    if (!via.IsSequence()) p.fail("via", "expected a list of [x, y, z] points");
    for (const auto& item : via) {
      if (!item.IsSequence() || item.size() != 3) p.fail("via", "each via point is [x, y, z]");
      s.via.emplace_back(item[0].as<double>(), item[1].as<double>(), item[2].as<double>());
      if (!s.via.back().allFinite()) p.fail("via", "non-finite via point");
    }
  }
  const Parameters v = p.child("vehicle");
  s.limits.max_speed_mps = v.get_double("max_speed_mps", s.limits.max_speed_mps, 0.05, 20);
  s.limits.max_vertical_speed_mps = v.get_double("max_vertical_speed_mps", s.limits.max_vertical_speed_mps, 0.05, 10);
  s.limits.max_accel_mps2 = v.get_double("max_accel_mps2", s.limits.max_accel_mps2, 0.05, 50);
  s.limits.max_yaw_rate_rps = v.get_double("max_yaw_rate_rps", s.limits.max_yaw_rate_rps, 0.05, 10);
  s.vehicle_radius_m = v.get_double("radius_m", s.vehicle_radius_m, 0.05, 5);
  s.wind_mps = read_vec3(v, "wind_mps", s.wind_mps);
  s.follower.cruise_speed_mps = v.get_double("cruise_speed_mps", s.limits.max_speed_mps, 0.05, 20);
  s.follower.lookahead_m = v.get_double("lookahead_m", s.follower.lookahead_m, 0.1, 10);
  v.reject_unknown();
  const Parameters c = p.child("camera");
  s.camera_rate_hz = c.get_double("rate_hz", s.camera_rate_hz, 1, 100);
  s.image_width = static_cast<int>(c.get_int("width", s.image_width, 64, 4096));
  s.image_height = static_cast<int>(c.get_int("height", s.image_height, 48, 4096));
  s.max_disparity = static_cast<int>(c.get_int("max_disparity", s.max_disparity, 16, 256));
  if (s.max_disparity % 16 != 0) c.fail("max_disparity", "must be a multiple of 16");
  c.reject_unknown();
  const Parameters m = p.child("mapping");
  s.map_resolution_m = m.get_double("resolution_m", s.map_resolution_m, 0.02, 1.0);
  s.max_range_m = m.get_double("max_range_m", s.max_range_m, 0.5, 50);
  m.reject_unknown();
  const Parameters pl = p.child("planning");
  s.safety_radius_m = pl.get_double("safety_radius_m", s.safety_radius_m, 0.0, 10);
  s.planning_resolution_m = pl.get_double("resolution_m", s.planning_resolution_m, s.map_resolution_m, 2.0);
  pl.reject_unknown();
  s.max_time_s = p.get_double("max_time_s", s.max_time_s, 1, 36000);
  s.pose_source = p.get_choice("pose_source", s.pose_source, {"odometry", "ground_truth"});
  const Parameters pass = p.child("pass");
  s.pass.reach_goal = pass.get_bool("reach_goal", s.pass.reach_goal);
  s.pass.max_collisions = static_cast<int>(pass.get_int("max_collisions", s.pass.max_collisions, 0, 100000));
  s.pass.min_clearance_m = pass.get_double("min_clearance_m", s.pass.min_clearance_m, 0, 100);
  pass.reject_unknown();
  p.reject_unknown();
  return s;
}

nlohmann::json MissionResult::to_json(const MissionSpec& spec) const {
  std::vector<double> latency, depth, odom, map, plan;
  for (const auto& s : steps) {
    latency.push_back(s.pipeline_ms());
    depth.push_back(s.depth_ms);
    odom.push_back(s.odometry_ms);
    map.push_back(s.mapping_ms);
    plan.push_back(s.planning_ms);
  }
  auto stat = [](const std::vector<double>& v) {
    return nlohmann::json{{"median", percentile(v, 0.5)}, {"p95", percentile(v, 0.95)}};
  };
  nlohmann::json j;
  j["mission"] = spec.name;
  j["world"] = spec.world;
  j["passed"] = passed;
  j["failure"] = failure;
  j["reached_goal"] = reached_goal;
  j["collisions"] = collisions;
  j["min_clearance_m"] = min_clearance_m;
  j["min_ground_clearance_m"] = min_ground_clearance_m;
  j["path_length_m"] = path_length_m;
  j["optimal_length_m"] = optimal_length_m;
  j["path_ratio"] = optimal_length_m > 0 ? path_length_m / optimal_length_m : 0.0;
  j["ate_rmse_m"] = ate_rmse_m;
  j["flight_time_s"] = flight_time_s;
  j["replans"] = replans;
  j["tracking_lost_frames"] = tracking_lost;
  j["frames"] = steps.size();
  j["latency_ms"] = stat(latency);
  j["stage_ms"] = {{"stereo_depth", stat(depth)}, {"odometry", stat(odom)}, {"mapping", stat(map)},
                   {"planning", stat(plan)}};
  j["wall_time_s"] = wall_time_s;
  j["cpu_time_s"] = cpu_time_s;
  j["peak_rss_mb"] = peak_rss_mb;
  j["mode"] = "lockstep, one process";
  j["pose_source"] = spec.pose_source;
  j["pass_criteria"] = {{"reach_goal", spec.pass.reach_goal},
                        {"max_collisions", spec.pass.max_collisions},
                        {"min_clearance_m", spec.pass.min_clearance_m}};
  return j;
}

MissionResult run_mission(const MissionSpec& spec, const RunOptions& options) {
  const auto wall0 = Clock::now();
  MissionResult result;
  const sim::World world = sim::World::load(spec.world);
  const StereoCalibration calib = sim::default_sim_calibration(spec.image_width, spec.image_height,
                                                               spec.image_width == 640 ? 0.0 : 74.6);
  sim::RenderOptions ro;
  ro.max_range = 60.0;
  sim::StereoRenderer renderer(world, calib, ro);

  stereo::StereoDepthOptions so;
  so.disparity.max_disparity = spec.max_disparity;
  so.cloud.max_range_m = spec.max_range_m;
  stereo::StereoDepth depth(calib, so);

  const Eigen::Isometry3d T_map_start =
      Eigen::Translation3d(spec.start) * Eigen::AngleAxisd(spec.start_yaw, Eigen::Vector3d::UnitZ());
  stereo_odometry::StereoOdometryOptions vo_options;
  vo_options.initial_pose = T_map_start;  // odom is aligned with map at take-off
  stereo_odometry::StereoOdometry odometry(calib, vo_options);
  const Eigen::Isometry3d T_base_camera = vo_options.T_base_camera;

  octomap_mapper::MapperOptions mo;
  mo.resolution = spec.map_resolution_m;
  mo.max_range = spec.max_range_m;
  mo.threads = 2;
  mo.keep_keyframes = false;
  octomap_mapper::Mapper mapper(mo);

  std::vector<Eigen::Vector3d> goals = spec.via;
  goals.push_back(spec.goal);
  size_t goal_index = 0;
  planning::Planner planner(planner_options(spec));
  planner.set_goal(goals[0]);
  planner.apply_changes(ground_slab(world, spec.map_resolution_m, 3.0));

  // The reference: the same planner on the ground-truth world, leg by leg from the start.
  {
    const auto slab = ground_slab(world, spec.map_resolution_m, 3.0);
    const auto truth = ground_truth_cells(world, spec.map_resolution_m);
    Eigen::Vector3d from = spec.start;
    for (const auto& g : goals) {
      planning::Planner reference(planner_options(spec));
      reference.set_goal(g);
      reference.apply_changes(slab);
      reference.apply_changes(truth);
      reference.update_start(from);
      const auto plan = reference.plan();
      if (!plan.has_path()) {
        result.optimal_length_m = 0;
        break;
      }
      result.optimal_length_m += plan.length_m + (plan.start_used - from).norm();
      from = g;
    }
  }

  Vehicle vehicle(spec.start, spec.start_yaw, spec.limits, spec.wind_mps);
  PathFollower follower(spec.follower);
  const double dt = 1.0 / spec.camera_rate_hz;
  const int max_steps = static_cast<int>(spec.max_time_s / dt);
  Progress progress("mission " + spec.name, static_cast<size_t>(max_steps), options.quiet);
  bool in_collision = false;
  Eigen::Isometry3d T_map_base_est = T_map_start;
  double sq_err = 0;
  for (int k = 0; k < max_steps; ++k) {
    const double t = k * dt;
    StageTimes times;
    const Eigen::Isometry3d T_map_base_true = vehicle.pose();

    auto t0 = Clock::now();
    const sim::StereoFrame frame = renderer.render(T_map_base_true, t);
    times.render_ms = ms_since(t0);

    t0 = Clock::now();
    const stereo::StereoDepthOutput d = depth.process(frame.left, frame.right);
    times.depth_ms = ms_since(t0);

    t0 = Clock::now();
    const auto vo = odometry.process(t, frame.left, frame.right);
    times.odometry_ms = ms_since(t0);
    if (vo.status != stereo_odometry::TrackingStatus::kOk) ++result.tracking_lost;
    T_map_base_est = spec.pose_source == "odometry" ? vo.T_odom_base : T_map_base_true;

    t0 = Clock::now();
    std::vector<Eigen::Vector3f> points, rays;
    points.reserve(d.cloud.points.size());
    for (const auto& p : d.cloud.points) points.emplace_back(p.x, p.y, p.z);
    for (const auto& r : d.cloud.free_rays) rays.emplace_back(r.x, r.y, r.z);
    const auto inserted = mapper.insert(points, rays, T_map_base_est * T_base_camera);
    std::vector<planning::CellChange> changes;
    append_changes(inserted.delta, &changes);
    times.mapping_ms = ms_since(t0);

    t0 = Clock::now();
    planner.apply_changes(changes);
    planner.update_start(Eigen::Vector3d(T_map_base_est.translation()));
    const planning::PlanResult plan = planner.plan();
    if (!changes.empty()) ++result.replans;
    KLOG_DEBUG("mission", "t=" << t << " plan " << planning::to_string(plan.status) << (plan.fallback_used ? " (fallback)" : "")
                                << " path " << plan.smoothed_path.size() << " changes " << changes.size()
                                << " est " << T_map_base_est.translation().transpose());
    // A start or goal inside the inflation (take-off near the ground, a goal next to a wall)
    // is flown via the planner's documented fallback: the nearest free cell.
    const bool flyable = plan.has_path() && (plan.status == planning::PlanStatus::kPathValid ||
                                             ((plan.status == planning::PlanStatus::kStartInObstacle ||
                                               plan.status == planning::PlanStatus::kGoalInObstacle) &&
                                              plan.fallback_used));
    if (flyable) {
      std::vector<Eigen::Vector3d> path;
      path.push_back(T_map_base_est.translation());
      path.insert(path.end(), plan.smoothed_path.begin(), plan.smoothed_path.end());
      follower.set_path(path);
      result.last_path = plan.smoothed_path;
    } else {
      follower.clear();  // hover: never fly a stale path
    }
    times.planning_ms = ms_since(t0);

    t0 = Clock::now();
    const double yaw_est = std::atan2(T_map_base_est.linear()(1, 0), T_map_base_est.linear()(0, 0));
    const VehicleCommand cmd = follower.command(T_map_base_est.translation(), yaw_est);
    times.control_ms = ms_since(t0);
    result.steps.push_back(times);

    // Ground-truth scoring.
    const Eigen::Vector3d p_true = T_map_base_true.translation();
    const Eigen::Vector3d p_est = T_map_base_est.translation();
    result.true_positions.push_back(p_true);
    result.estimated_positions.push_back(p_est);
    result.times.push_back(t);
    sq_err += (p_true - p_est).squaredNorm();
    const double clearance = obstacle_clearance(world, p_true, t);
    result.min_clearance_m = std::min(result.min_clearance_m, clearance);
    result.min_ground_clearance_m = std::min(result.min_ground_clearance_m, p_true.z() - world.ground_height());
    const bool colliding = clearance < spec.vehicle_radius_m || p_true.z() - world.ground_height() < 0.0;
    if (colliding && !in_collision) ++result.collisions;
    in_collision = colliding;
    if ((p_true - goals[goal_index]).norm() < spec.goal_tolerance_m) {
      if (goal_index + 1 == goals.size()) {
        result.reached_goal = true;
        result.flight_time_s = t;
        break;
      }
      planner.set_goal(goals[++goal_index]);
    }
    vehicle.step(cmd, dt);
    result.flight_time_s = t + dt;
    progress.update(static_cast<size_t>(k + 1));
  }
  progress.finish();
  result.path_length_m = path_length(result.true_positions);
  result.ate_rmse_m = result.true_positions.empty() ? 0 : std::sqrt(sq_err / result.true_positions.size());
  if (spec.pass.reach_goal && !result.reached_goal) result.failure = "goal not reached within max_time_s";
  else if (result.collisions > spec.pass.max_collisions) result.failure = "collisions";
  else if (result.min_clearance_m < spec.pass.min_clearance_m)
    result.failure = "minimum clearance below " + std::to_string(spec.pass.min_clearance_m) + " m";
  result.passed = result.failure.empty();

  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  result.cpu_time_s = usage.ru_utime.tv_sec + usage.ru_stime.tv_sec +
                      1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  result.peak_rss_mb = static_cast<double>(usage.ru_maxrss) / 1024.0;
  result.wall_time_s = std::chrono::duration<double>(Clock::now() - wall0).count();

  if (!options.out_dir.empty()) {
    std::filesystem::create_directories(options.out_dir);
    const std::string dir = options.out_dir + "/";
    std::ofstream(dir + "report.json") << result.to_json(spec).dump(2) << "\n";
    Trajectory est, gt;
    for (size_t i = 0; i < result.times.size(); ++i) {
      StampedPose a, b;
      a.t = b.t = result.times[i];
      a.T_world_body.translation() = result.estimated_positions[i];
      b.T_world_body.translation() = result.true_positions[i];
      est.push_back(a);
      gt.push_back(b);
    }
    write_trajectory(dir + "estimate.tum", est, TrajectoryFormat::kTum);
    write_trajectory(dir + "groundtruth.tum", gt, TrajectoryFormat::kTum);
    mapper.tree().writeBinaryConst(dir + "map.bt");
    octomap_mapper::RenderOverlays overlays;
    overlays.trajectory = result.true_positions;
    overlays.path = result.last_path;
    try {
      cv::imwrite(dir + "map.png", octomap_mapper::render_map(mapper.tree(), overlays));
    } catch (const std::exception& e) {
      KLOG_WARN("mission", "map picture skipped: " << e.what());
    }
    draw_timing_plot(result.steps, dir + "timing.png");
  }
  return result;
}

}  // namespace kestrel::mission
