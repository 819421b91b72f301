#include "kestrel/mission/mission.h"

#include <sys/resource.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/common/parameters.h"
#include "kestrel/common/progress.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/dstar_planner/octree_changes.h"
#include "kestrel/graph_slam/graph_slam.h"
#include "kestrel/dstar_planner/planner.h"
#include "kestrel/octomap_mapper/map_render.h"
#include "kestrel/octomap_mapper/mapper.h"
#include "kestrel/stereo_depth/stereo_depth.h"
#include "kestrel/stereo_odometry/stereo_odometry.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/world.h"
// The VO -> SLAM keyframe glue shared with `kestrel slam run` and the graph_slam component.
#include "../../graph_slam/src/vo_keyframe.h"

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

// Region the planning grid is allocated over before take-off: the slab's footprint, from 1 m
// below the ground to the sensing range above the highest of world, start and goals. Map deltas
// inside it never grow the grid in flight (a growth reallocates the whole grid: 0.15-0.85 s on
// ci_iron_tank when the climb made rays reach above the first box).
Eigen::AlignedBox3d planner_reserve(const sim::World& world, const MissionSpec& spec,
                                    const std::vector<Eigen::Vector3d>& goals, const Eigen::Vector3d& start) {
  const Eigen::AlignedBox3d b = world.bounds();
  double top = std::max(b.max().z(), start.z());
  for (const Eigen::Vector3d& g : goals) top = std::max(top, g.z());
  const double margin = 3.0;  // as ground_slab()
  return Eigen::AlignedBox3d(Eigen::Vector3d(b.min().x() - margin, b.min().y() - margin, world.ground_height() - 1.0),
                             Eigen::Vector3d(b.max().x() + margin, b.max().y() + margin, top + spec.max_range_m));
}

// Ground-truth occupancy of the world at take-off at the map resolution: every cell centre (on a
// lattice from the world bounds' corner) inside a primitive or closer than half a cell to its
// surface. Each primitive only visits the cells of its own bounding box: sweeping the whole
// bounds (loop_course: 78 x 55 x 14 m = 60 M cells, each against every primitive) took minutes
// before the first frame.
std::vector<planning::CellChange> ground_truth_cells(const sim::World& world, double resolution) {
  const Eigen::AlignedBox3d b = world.bounds();
  const double half = 0.5 * resolution;
  const Eigen::Vector3d origin(b.min().x(), b.min().y(), world.ground_height() + half);
  const Eigen::Vector3d top(b.max().x(), b.max().y(), b.max().z() + resolution);
  Eigen::Vector3i n;
  for (int a = 0; a < 3; ++a) n[a] = std::max(0, static_cast<int>(std::floor((top[a] - origin[a]) / resolution)) + 1);
  std::vector<bool> marked(static_cast<size_t>(n.x()) * n.y() * n.z(), false);
  std::vector<planning::CellChange> out;
  for (const sim::Primitive& prim : world.primitives_at(0.0)) {
    const Eigen::AlignedBox3d box = sim::bounds(prim);
    Eigen::Vector3i lo, hi;
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::max(0, static_cast<int>(std::ceil((box.min()[a] - half - origin[a]) / resolution)));
      hi[a] = std::min(n[a] - 1, static_cast<int>(std::floor((box.max()[a] + half - origin[a]) / resolution)));
    }
    for (int i = lo.x(); i <= hi.x(); ++i)
      for (int j = lo.y(); j <= hi.y(); ++j)
        for (int k = lo.z(); k <= hi.z(); ++k) {
          const size_t index = (static_cast<size_t>(i) * n.y() + j) * n.z() + k;
          if (marked[index]) continue;
          const Eigen::Vector3d p = origin + resolution * Eigen::Vector3d(i, j, k);
          if (sim::signed_distance(prim, p) >= half) continue;
          marked[index] = true;
          out.push_back(planning::CellChange::from_point(p, resolution, 1.0f));
        }
  }
  return out;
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

double process_cpu_s(const rusage& u) {
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

/// Lowers the calling thread's priority by `increment` nice levels relative to where it is (a
/// mission run under `nice -n 19` stays at 19; an absolute setpriority would raise it, and root may).
/// Linux: the calling thread only; its future threads inherit it. Failing is harmless.
void lower_thread_priority(int increment) {
  const auto tid = static_cast<id_t>(::gettid());
  errno = 0;
  const int base = getpriority(PRIO_PROCESS, tid);
  if (base == -1 && errno != 0) return;
  (void)setpriority(PRIO_PROCESS, tid, std::min(19, base + increment));
}

std::string format_m(double metres) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", metres);
  return buf;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
}

}  // namespace

std::vector<Eigen::Vector3d> MissionSpec::targets() const {
  std::vector<Eigen::Vector3d> points = via;
  points.push_back(goal);
  return points;
}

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
  s.no_progress_timeout_s = p.get_double("no_progress_timeout_s", s.no_progress_timeout_s, 0, 36000);
  s.pose_source = p.get_choice("pose_source", s.pose_source, {"odometry", "ground_truth"});
  const Parameters sl = p.child("slam");
  s.slam.enabled = sl.get_bool("enabled", s.slam.enabled);
  s.slam.keyframe_translation_m = sl.get_double("keyframe_translation_m", s.slam.keyframe_translation_m, 0.05, 10);
  s.slam.keyframe_rotation_deg = sl.get_double("keyframe_rotation_deg", s.slam.keyframe_rotation_deg, 1, 90);
  s.slam.loop_threshold = sl.get_double("loop_threshold", s.slam.loop_threshold, 0.01, 0.99);
  s.slam.min_inliers = static_cast<int>(sl.get_int("min_inliers", s.slam.min_inliers, 6, 1000));
  s.slam.max_node_features =
      static_cast<int>(sl.get_int("max_node_features", s.slam.max_node_features, 0, 100000));
  s.slam.reintegrate_map = sl.get_bool("reintegrate_map", s.slam.reintegrate_map);
  sl.reject_unknown();
  const Parameters rt = p.child("realtime");
  s.realtime.map_every_n_frames =
      static_cast<int>(rt.get_int("map_every_n_frames", s.realtime.map_every_n_frames, 1, 1000));
  s.realtime.slam_nice = static_cast<int>(rt.get_int("slam_nice", s.realtime.slam_nice, 0, 19));
  rt.reject_unknown();
  const Parameters pass = p.child("pass");
  s.pass.reach_goal = pass.get_bool("reach_goal", s.pass.reach_goal);
  s.pass.max_collisions = static_cast<int>(pass.get_int("max_collisions", s.pass.max_collisions, 0, 100000));
  s.pass.min_clearance_m = pass.get_double("min_clearance_m", s.pass.min_clearance_m, 0, 100);
  s.pass.max_via_skipped = static_cast<int>(pass.get_int("max_via_skipped", s.pass.max_via_skipped, 0, 100000));
  pass.reject_unknown();
  p.reject_unknown();
  return s;
}

nlohmann::json MissionResult::to_json(const MissionSpec& spec) const {
  std::vector<double> latency, depth, odom, slam_ms, map, plan, render, wait;
  for (const auto& s : steps) {
    latency.push_back(s.end_to_end_ms);
    depth.push_back(s.depth_ms);
    odom.push_back(s.odometry_ms);
    map.push_back(s.mapping_ms);
    plan.push_back(s.planning_ms);
    render.push_back(s.render_ms);
    wait.push_back(s.wait_ms);
    if (s.slam_ms > 0) slam_ms.push_back(s.slam_ms);  // keyframes only
  }
  if (realtime.enabled && slam_ms.empty()) slam_ms = realtime.slam_process_ms;  // SLAM on its own thread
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
  nlohmann::json targets_json = nlohmann::json::array();
  int via_skipped = 0;
  for (size_t i = 0; i < targets.size(); ++i) {
    const TargetOutcome& o = targets[i];
    via_skipped += o.state == TargetOutcome::State::kSkipped;
    targets_json.push_back({{"kind", i + 1 == targets.size() ? "goal" : "via"},
                            {"point", {o.point.x(), o.point.y(), o.point.z()}},
                            {"state", to_string(o.state)},
                            {"t_s", o.t_s},
                            {"estimate_distance_m", o.estimate_distance_m}});
  }
  j["targets"] = targets_json;
  j["via_skipped"] = via_skipped;
  j["tracking_lost_frames"] = tracking_lost;
  j["frames"] = steps.size();
  j["latency_ms"] = stat(latency);
  j["stage_ms"] = {{"render", stat(render)}, {"wait", stat(wait)},       {"stereo_depth", stat(depth)},
                   {"odometry", stat(odom)},   {"slam_keyframe", stat(slam_ms)}, {"mapping", stat(map)},
                   {"planning", stat(plan)}};
  j["slam"] = {{"enabled", slam.enabled},
               {"nodes", slam.nodes},
               {"loops_accepted", slam.loops_accepted},
               {"loops_rejected", slam.loops_rejected},
               {"optimizations", slam.optimizations},
               {"map_rebuilds", slam.map_rebuilds},
               {"ate_vo_rmse_m", slam.ate_vo_rmse_m},
               {"ate_slam_rmse_m", slam.ate_slam_rmse_m},
               {"ate_keyframes_rmse_m", slam.ate_keyframes_rmse_m},
               {"step_ms", {{"signature", stat(slam.signature_ms)},
                            {"loop_closure", stat(slam.loop_closure_ms)},
                            {"optimization", stat(slam.optimization_ms)},
                            {"total", stat(slam.total_ms)}}}};
  if (realtime.enabled) {
    auto stage = [&](const StageRecord& r) { return nlohmann::json{{"frames", r.frames}, {"latency_ms", stat(r.latency_ms)}}; };
    j["realtime"] = {{"camera_rate_hz", realtime.camera_rate_hz},
                     {"resolution", {spec.image_width, spec.image_height}},
                     {"map_every_n_frames", realtime.map_every_n_frames},
                     {"frames_expected", realtime.frames_expected},
                     {"frames_rendered", realtime.frames_rendered},
                     {"frames_processed", realtime.frames_processed},
                     {"frames_dropped", realtime.frames_dropped},
                     {"camera_dropped", realtime.camera_dropped},
                     {"map_offered", realtime.map_offered},
                     {"map_dropped", realtime.map_dropped},
                     {"kept_up", realtime.kept_up},
                     {"stale_hover_s", realtime.stale_hover_s},
                     // Frames each stage finished and image stamp -> that stage's output.
                     {"stages",
                      {{"render", stage(realtime.render)},
                       {"stereo_depth", stage(realtime.depth)},
                       {"odometry", stage(realtime.odometry)},
                       {"slam_keyframe", stage(realtime.slam)},
                       {"mapping", stage(realtime.mapping)},
                       {"planning", stage(realtime.planning)}}}};
  }
  j["wall_time_s"] = wall_time_s;
  j["cpu_time_s"] = cpu_time_s;
  j["peak_rss_mb"] = peak_rss_mb;
  j["mode"] = realtime.enabled ? "real time, one process" : "lockstep, one process";
  j["pose_source"] = spec.pose_source;
  j["pass_criteria"] = {{"reach_goal", spec.pass.reach_goal},
                        {"max_collisions", spec.pass.max_collisions},
                        {"min_clearance_m", spec.pass.min_clearance_m}};
  return j;
}

namespace {

// Points closer together than half a map voxel at the maximum range hit the same voxels and
// cross the same free voxels, so every n-th pixel suffices; fewer points keep the mapper's
// keyframe store (re-integration after loop closures) small and the insertion fast.
int cloud_pixel_stride(const StereoCalibration& calib, const MissionSpec& spec) {
  return std::max(1, static_cast<int>(std::floor(0.5 * spec.map_resolution_m * calib.fx / spec.max_range_m)));
}

// One camera frame after the front stage (stereo depth in parallel with VO -> SLAM).
struct Perception {
  double t = 0;                       ///< image stamp, simulated seconds
  Clock::time_point stamp;            ///< image stamp, wall clock
  Eigen::Isometry3d T_map_base_true = Eigen::Isometry3d::Identity();  ///< scoring only
  std::vector<Eigen::Vector3f> points, rays;         ///< camera optical frame
  bool dense = false;                 ///< the disparity was computed (points/rays are valid)
  Eigen::Isometry3d T_odom_base = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_map_base = Eigen::Isometry3d::Identity();  ///< what the vehicle flies on
  stereo_odometry::TrackingStatus status = stereo_odometry::TrackingStatus::kOk;
  int64_t node = -1;                  ///< SLAM node (= mapper keyframe id) of this frame, -1 = none
  /// Set when the pose graph was optimised on this frame: T_map_camera of every node.
  std::map<int64_t, Eigen::Isometry3d> corrected_cameras;
  StageTimes times;
};

// Stereo depth, VO, graph SLAM, mapper and planner of one mission. perceive() and
// map_and_plan() may run on two different threads (they share no state but the real-time SLAM
// hand-over below, which is locked); each of them must only be called from one thread at a time.
//
// Real time (`realtime`): graph SLAM runs on its own thread. A keyframe's place recognition,
// verification and optimisation take several camera periods (loop_course, 640x480 under load:
// median 193 ms), so calling it from the VO thread would make the VO skip frames at every
// keyframe. The VO hands the keyframe over and flies on the newest map->odom SLAM has published;
// a loop correction reaches the mapper with the next frame it integrates. Lockstep keeps SLAM
// inline (deterministic).
class Pipeline {
 public:
  Pipeline(const MissionSpec& spec, const sim::World& world, const StereoCalibration& calib,
           const Eigen::Isometry3d& T_map_start, std::vector<Eigen::Vector3d> goals, bool realtime)
      : spec_(spec), goals_(std::move(goals)), blocking_rebuilds_(!realtime), async_slam_(realtime),
        depth_(calib, depth_options(spec, calib)),
        odometry_(calib, odometry_options(spec, T_map_start)),
        T_base_camera_(odometry_.options().T_base_camera),
        mapper_(mapper_options(spec)),
        slab_(ground_slab(world, spec.map_resolution_m, 3.0)),
        reserve_(planner_reserve(world, spec, goals_, T_map_start.translation())) {
    if (spec.slam.enabled) {
      graph_slam::GraphSlamOptions so;
      so.camera = {calib.fx, calib.fy, calib.cx, calib.cy};
      so.T_base_camera = T_base_camera_;
      so.filter.accept_threshold = spec.slam.loop_threshold;
      so.verifier.min_inliers = spec.slam.min_inliers;
      so.max_node_features = static_cast<size_t>(spec.slam.max_node_features);
      slam_ = std::make_unique<graph_slam::GraphSlam>(so);
      if (async_slam_) slam_thread_ = std::thread([this] { slam_loop(); });
    }
    reset_planner();
  }
  ~Pipeline() { finish_slam(); }
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Real time: processes the keyframes still queued and stops the SLAM thread (before the
  /// final optimisation and the scoring read the graph). Rethrows a SLAM failure.
  void finish_slam() {
    if (!slam_thread_.joinable()) return;
    {
      std::lock_guard<std::mutex> lock(slam_mutex_);
      slam_stop_ = true;
    }
    slam_cv_.notify_all();
    slam_thread_.join();
  }
  void rethrow_slam_failure() {
    std::lock_guard<std::mutex> lock(slam_mutex_);
    if (slam_failure_) std::rethrow_exception(slam_failure_);
  }
  /// Real time: keyframes SLAM finished, image stamp -> its output; and its own ms per keyframe.
  StageRecord slam_stage() {
    std::lock_guard<std::mutex> lock(slam_mutex_);
    return slam_stage_;
  }
  std::vector<double> slam_ms() {
    std::lock_guard<std::mutex> lock(slam_mutex_);
    return slam_ms_;
  }

  /// `stamp`: the image's wall-clock stamp, the origin of the per-stage latencies.
  /// `dense_wanted`: the mapper will take this frame, so its disparity is computed alongside the
  /// VO. Otherwise (real time, a frame between two mapped ones) the VO runs alone and the
  /// disparity is computed only if the VO makes the frame a keyframe, which the mapper always
  /// takes: at 640x480 the disparity is the largest per-frame cost after the renderer.
  Perception perceive(double t, Clock::time_point stamp, const sim::StereoFrame& frame,
                      const Eigen::Isometry3d& T_map_base_true, bool dense_wanted = true) {
    Perception p;
    p.t = t;
    p.stamp = stamp;
    p.T_map_base_true = T_map_base_true;
    std::future<void> estimate;
    if (dense_wanted) {
      // VO + SLAM on a second thread while this one computes the disparity: independent inputs,
      // so the result does not depend on the scheduling (lockstep stays deterministic).
      estimate = std::async(std::launch::async, [&] { estimate_pose(t, frame, &p); });
    } else {
      estimate_pose(t, frame, &p);
      if (p.node < 0 && p.corrected_cameras.empty()) return finish_perception(std::move(p));
    }
    const auto t0 = Clock::now();
    stereo::StereoDepthOutput d;
    try {
      d = depth_.process(frame.left, frame.right);
    } catch (...) {
      if (estimate.valid()) estimate.wait();
      throw;
    }
    p.dense = true;
    p.points.reserve(d.cloud.points.size());
    for (const auto& q : d.cloud.points) p.points.emplace_back(q.x, q.y, q.z);
    p.rays.reserve(d.cloud.free_rays.size());
    for (const auto& r : d.cloud.free_rays) p.rays.emplace_back(r.x, r.y, r.z);
    p.times.depth_ms = ms_since(t0);
    p.times.depth_done_ms = ms_since(stamp);
    if (estimate.valid()) estimate.get();
    return finish_perception(std::move(p));
  }

  struct PlanOutput {
    bool flyable = false;
    bool replanned = false;
    std::vector<Eigen::Vector3d> path;  ///< smoothed, map frame
  };

  /// What integrate() did to the map since the last plan().
  struct MapUpdate {
    bool rebuilt = false;                      ///< the tree was replaced: the planner reloads it
    std::vector<planning::CellChange> changes;  ///< otherwise the cells that changed
  };

  /// Integrates the frame, re-integrates the map after a loop closure, replans from `start`
  /// (map frame; the newest estimate) to goal `goal_index`.
  PlanOutput map_and_plan(const Perception& p, const Eigen::Vector3d& start, size_t goal_index, StageTimes* times) {
    MapUpdate update;
    integrate(p, &update, times);
    return plan(update, start, goal_index, p.t, times);
  }

  /// Mapping half of map_and_plan(); several frames may be integrated before one plan().
  void integrate(const Perception& p, MapUpdate* update, StageTimes* times) {
    const auto t0 = Clock::now();
    bool rebuilt = false;
    std::map<int64_t, Eigen::Isometry3d> corrections = p.corrected_cameras;
    if (async_slam_) {
      std::lock_guard<std::mutex> lock(slam_mutex_);
      if (!pending_corrections_.empty()) corrections = std::move(pending_corrections_);
      pending_corrections_.clear();
    }
    if (!corrections.empty() && reintegrate() && mapper_.update_poses(corrections) > 0) {
      ++map_rebuilds_;
      // Lockstep waits for the re-integrated map so that runs are reproducible; in real time it
      // is swapped in by a later insert() while the pipeline keeps going.
      if (blocking_rebuilds_) rebuilt = mapper_.wait_for_rebuild().has_value();
    }
    // In real time SLAM runs on its own thread: it may already have corrected this very keyframe,
    // and the pose the frame was estimated at must not overwrite that correction in the store.
    Eigen::Isometry3d T_map_camera = p.T_map_base * T_base_camera_;
    if (const auto corrected = corrections.find(p.node); p.node >= 0 && corrected != corrections.end())
      T_map_camera = corrected->second;
    const auto inserted = mapper_.insert(p.points, p.rays, T_map_camera, reintegrate() ? p.node : -1);
    update->rebuilt = update->rebuilt || rebuilt || inserted.rebuilt;
    if (update->rebuilt) update->changes.clear();
    else append_changes(inserted.delta, &update->changes);
    times->mapping_ms = ms_since(t0);
    times->mapping_done_ms = ms_since(p.stamp);
  }

  /// Planning half: applies `update` and replans from `start`; `t` (frame time, s) is the map time
  /// of the changes (GridOptions::obstacle_hold_s) and goes into the log.
  PlanOutput plan(const MapUpdate& update, const Eigen::Vector3d& start, size_t goal_index, double t,
                  StageTimes* times) {
    const bool rebuilt = update.rebuilt;
    const std::vector<planning::CellChange>& changes = update.changes;
    const auto t0 = Clock::now();
    PlanOutput out;
    if (goal_index != goal_index_) {
      goal_index_ = goal_index;
      planner_->set_goal(goals_[goal_index_]);
    }
    if (rebuilt) reset_planner();  // the tree object was replaced: no delta relates the two maps
    else planner_->apply_changes(changes, t);  // the frame time drives the planner's obstacle hold, as a delta's stamp does
    out.replanned = rebuilt || !changes.empty();
    planner_->update_start(start);
    const planning::PlanResult plan = planner_->plan();
    KLOG_DEBUG("mission", "t=" << t << " plan " << planning::to_string(plan.status)
                                << (plan.fallback_used ? " (fallback)" : "") << " path " << plan.smoothed_path.size()
                                << " changes " << changes.size() << " est " << start.transpose());
    // A start or goal inside the inflation (take-off near the ground, a goal next to a wall)
    // is flown via the planner's documented fallback: the nearest free cell.
    out.flyable = plan.has_path() && (plan.status == planning::PlanStatus::kPathValid ||
                                      ((plan.status == planning::PlanStatus::kStartInObstacle ||
                                        plan.status == planning::PlanStatus::kGoalInObstacle) &&
                                       plan.fallback_used));
    if (out.flyable) out.path = plan.smoothed_path;
    times->planning_ms = ms_since(t0);
    return out;
  }

  /// Waits for a pending re-integration (end of a real-time run) so the saved map is final.
  void finish_mapping() { mapper_.wait_for_rebuild(); }
  /// After the flight and the closing optimisation: the map is re-integrated at the final graph
  /// (also catching a correction SLAM made after the last integrated frame), so the saved map
  /// matches the poses the report scores. The mapper skips it when no keyframe moved appreciably.
  void reintegrate_final_graph() {
    if (reintegrate() && slam_->num_nodes() > 0) {
      if (mapper_.update_poses(graph_camera_poses()) > 0) ++map_rebuilds_;
    }
    mapper_.wait_for_rebuild();
  }
  const octomap_mapper::Mapper& mapper() const { return mapper_; }
  const graph_slam::GraphSlam* slam() const { return slam_.get(); }
  graph_slam::GraphSlam* slam() { return slam_.get(); }
  int map_rebuilds() const { return map_rebuilds_; }
  int optimizations() const { return optimizations_; }

 private:
  static stereo::StereoDepthOptions depth_options(const MissionSpec& spec, const StereoCalibration& calib) {
    stereo::StereoDepthOptions so;
    so.disparity.max_disparity = spec.max_disparity;
    so.cloud.max_range_m = spec.max_range_m;
    so.cloud.pixel_stride = cloud_pixel_stride(calib, spec);
    return so;
  }
  static stereo_odometry::StereoOdometryOptions odometry_options(const MissionSpec& spec,
                                                                 const Eigen::Isometry3d& T_map_start) {
    stereo_odometry::StereoOdometryOptions vo;
    vo.initial_pose = T_map_start;  // odom is aligned with map at take-off
    if (spec.slam.enabled) {        // the keyframe policy sets the SLAM node density
      vo.keyframe_translation_m = spec.slam.keyframe_translation_m;
      vo.keyframe_rotation_rad = spec.slam.keyframe_rotation_deg * M_PI / 180.0;
    }
    return vo;
  }
  static octomap_mapper::MapperOptions mapper_options(const MissionSpec& spec) {
    octomap_mapper::MapperOptions mo;
    mo.resolution = spec.map_resolution_m;
    mo.max_range = spec.max_range_m;
    mo.threads = 2;
    mo.keep_keyframes = spec.slam.enabled && spec.slam.reintegrate_map;
    return mo;
  }
  bool reintegrate() const { return slam_ && spec_.slam.reintegrate_map; }

  /// T_map_camera of every graph node, keyed by node id (= mapper keyframe id). Called from the
  /// thread that runs SLAM, or after finish_slam() has joined it.
  std::map<int64_t, Eigen::Isometry3d> graph_camera_poses() const {
    std::map<int64_t, Eigen::Isometry3d> cameras;
    const std::vector<Eigen::Isometry3d> poses = slam_->poses();
    for (size_t i = 0; i < poses.size(); ++i) cameras[static_cast<int64_t>(i)] = poses[i] * T_base_camera_;
    return cameras;
  }

  Perception finish_perception(Perception p) const {
    if (spec_.pose_source == "ground_truth") p.T_map_base = p.T_map_base_true;
    return p;
  }

  void estimate_pose(double t, const sim::StereoFrame& frame, Perception* p) {
    auto t0 = Clock::now();
    const auto vo = odometry_.process(t, frame.left, frame.right);
    p->times.odometry_ms = ms_since(t0);
    p->times.odometry_done_ms = ms_since(p->stamp);
    p->status = vo.status;
    p->T_odom_base = vo.T_odom_base;
    if (slam_ && async_slam_) {
      since_keyframe_.add(vo);
      if (vo.is_keyframe && vo.status == stereo_odometry::TrackingStatus::kOk) {
        std::lock_guard<std::mutex> lock(slam_mutex_);
        if (slam_failure_) std::rethrow_exception(slam_failure_);
        // Every processed keyframe becomes the next node of the (fresh) graph: its id is known
        // now, so the mapper can store the cloud under it (checked when SLAM has run).
        p->node = slam_submitted_++;
        slam_queue_.push_back({graph_slam::to_slam_keyframe(odometry_.last_keyframe(), since_keyframe_.take(), vo),
                               p->stamp, p->node});
        slam_cv_.notify_all();
      }
      std::lock_guard<std::mutex> lock(slam_mutex_);
      p->T_map_base = T_map_odom_ * vo.T_odom_base;
      p->times.estimate_done_ms = ms_since(p->stamp);
      return;
    }
    if (slam_) {
      since_keyframe_.add(vo);
      // Lost/reset frames carry no trustworthy motion: they never become nodes.
      if (vo.is_keyframe && vo.status == stereo_odometry::TrackingStatus::kOk) {
        t0 = Clock::now();
        const graph_slam::SlamOutput out =
            slam_->process(graph_slam::to_slam_keyframe(odometry_.last_keyframe(), since_keyframe_.take(), vo));
        p->node = out.node;
        T_map_odom_ = out.T_map_odom;
        if (out.optimized) ++optimizations_;
        // Re-integrate only after an optimisation that kept its new loop edge. When the consistency
        // check switched the new edge off, the optimisation ran on the graph it already had: the
        // keyframes barely move, and a rebuild would re-insert every keyframe cloud for nothing
        // (urban_canyon: 58 rebuilds, 0 loops kept).
        if (out.optimized && out.loop && out.loop->accepted) p->corrected_cameras = graph_camera_poses();
        p->times.slam_ms = ms_since(t0);
      }
    }
    p->T_map_base = T_map_odom_ * vo.T_odom_base;
    p->times.estimate_done_ms = ms_since(p->stamp);
  }

  // Real time: the SLAM thread. Keyframes are never dropped (each is a graph node and a mapper
  // keyframe); on stop the queue is drained so the node ids handed out all exist.
  void slam_loop() {
    // RealtimeSettings::slam_nice, relative to the process' niceness.
    lower_thread_priority(spec_.realtime.slam_nice);
    for (;;) {
      SlamJob job;
      {
        std::unique_lock<std::mutex> lock(slam_mutex_);
        slam_cv_.wait(lock, [&] { return slam_stop_ || !slam_queue_.empty(); });
        if (slam_queue_.empty() || slam_failure_) return;
        job = std::move(slam_queue_.front());
        slam_queue_.pop_front();
      }
      try {
        const auto t0 = Clock::now();
        const graph_slam::SlamOutput out = slam_->process(job.keyframe);
        if (out.node != job.node)
          throw std::logic_error("mission: SLAM node " + std::to_string(out.node) + " for keyframe expected as node " +
                                 std::to_string(job.node));
        std::map<int64_t, Eigen::Isometry3d> corrected;
        if (out.optimized && out.loop && out.loop->accepted) corrected = graph_camera_poses();  // as in lockstep
        std::lock_guard<std::mutex> lock(slam_mutex_);
        T_map_odom_ = out.T_map_odom;
        if (out.optimized) ++optimizations_;
        if (!corrected.empty()) pending_corrections_ = std::move(corrected);  // the newest supersedes
        slam_stage_.add(ms_since(job.stamp));
        slam_ms_.push_back(ms_since(t0));
      } catch (...) {
        std::lock_guard<std::mutex> lock(slam_mutex_);
        slam_failure_ = std::current_exception();
        return;
      }
    }
  }

  void reset_planner() {
    planner_ = std::make_unique<planning::Planner>(planner_options(spec_));
    planner_->reserve(reserve_.min(), reserve_.max());
    planner_->set_goal(goals_[goal_index_]);
    planner_->apply_changes(slab_);
    planner_->load_octree(mapper_.tree());
  }

  const MissionSpec& spec_;
  const std::vector<Eigen::Vector3d> goals_;
  const bool blocking_rebuilds_;
  const bool async_slam_;
  // Front stage (perceive).
  stereo::StereoDepth depth_;
  stereo_odometry::StereoOdometry odometry_;
  const Eigen::Isometry3d T_base_camera_;
  std::unique_ptr<graph_slam::GraphSlam> slam_;
  graph_slam::KeyframeCovariance since_keyframe_;
  Eigen::Isometry3d T_map_odom_ = Eigen::Isometry3d::Identity();
  // Back stage (map_and_plan).
  octomap_mapper::Mapper mapper_;
  const std::vector<planning::CellChange> slab_;
  const Eigen::AlignedBox3d reserve_;  // planning grid allocated up front (map frame, m)
  std::unique_ptr<planning::Planner> planner_;
  size_t goal_index_ = 0;
  int map_rebuilds_ = 0;
  int optimizations_ = 0;  // written by the front stage (real time: the SLAM thread, under slam_mutex_)
  // Real-time SLAM thread and its hand-overs (all under slam_mutex_, T_map_odom_ too in real time).
  struct SlamJob {
    graph_slam::Keyframe keyframe;
    Clock::time_point stamp;  // of the camera frame
    int64_t node = -1;
  };
  std::thread slam_thread_;
  std::mutex slam_mutex_;
  std::condition_variable slam_cv_;
  std::deque<SlamJob> slam_queue_;
  bool slam_stop_ = false;
  int64_t slam_submitted_ = 0;
  std::exception_ptr slam_failure_;
  std::map<int64_t, Eigen::Isometry3d> pending_corrections_;
  StageRecord slam_stage_;
  std::vector<double> slam_ms_;
};

// Ground-truth scoring, fed by the simulation (every vehicle step) and the pipeline (every
// processed frame).
class Scorer {
 public:
  Scorer(const sim::World& world, const MissionSpec& spec) : world_(world), spec_(spec) {}

  void vehicle_at(const Eigen::Vector3d& p_true, double t, MissionResult* r) {
    if (!flown_.empty()) r->path_length_m += (p_true - flown_.back()).norm();
    flown_.push_back(p_true);
    const double clearance = obstacle_clearance(world_, p_true, t);
    r->min_clearance_m = std::min(r->min_clearance_m, clearance);
    const double above_ground = p_true.z() - world_.ground_height();
    r->min_ground_clearance_m = std::min(r->min_ground_clearance_m, above_ground);
    const bool colliding = clearance < spec_.vehicle_radius_m || above_ground < 0.0;
    if (colliding && !in_collision_) ++r->collisions;
    in_collision_ = colliding;
  }

  void frame(const Perception& p, MissionResult* r) {
    const Eigen::Vector3d p_true = p.T_map_base_true.translation();
    r->true_positions.push_back(p_true);
    r->estimated_positions.push_back(p.T_map_base.translation());
    r->true_orientations.emplace_back(p.T_map_base_true.linear());
    r->estimated_orientations.emplace_back(p.T_map_base.linear());
    r->times.push_back(p.t);
    sq_flown_ += (p_true - p.T_map_base.translation()).squaredNorm();
    sq_vo_ += (p_true - p.T_odom_base.translation()).squaredNorm();
    if (p.status != stereo_odometry::TrackingStatus::kOk) ++r->tracking_lost;
  }

  void finish(const graph_slam::GraphSlam* slam, int optimizations, int map_rebuilds, MissionResult* r) const {
    const double n = static_cast<double>(std::max<size_t>(1, r->true_positions.size()));
    r->ate_rmse_m = std::sqrt(sq_flown_ / n);
    r->slam.enabled = slam != nullptr;
    r->slam.ate_vo_rmse_m = std::sqrt(sq_vo_ / n);
    r->slam.ate_slam_rmse_m = slam ? r->ate_rmse_m : 0.0;
    r->slam.map_rebuilds = map_rebuilds;
    r->slam.optimizations = optimizations;
    if (!slam) return;
    r->slam.nodes = static_cast<int>(slam->num_nodes());
    for (const auto& e : slam->loop_events()) (e.accepted ? r->slam.loops_accepted : r->slam.loops_rejected)++;
    for (const graph_slam::NodeStatistics& st : slam->statistics()) {
      r->slam.signature_ms.push_back(st.signature_ms);
      r->slam.loop_closure_ms.push_back(st.loop_closure_ms);
      if (st.optimization_ms > 0) r->slam.optimization_ms.push_back(st.optimization_ms);
      r->slam.total_ms.push_back(st.total_ms);
    }
    // Keyframe stamps are frame stamps: look the true position up by time.
    const std::vector<Eigen::Isometry3d> poses = slam->poses();
    double sq = 0;
    size_t matched = 0;
    for (size_t i = 0; i < poses.size(); ++i) {
      const double t = slam->node(static_cast<int>(i)).stamp;
      const auto it = std::lower_bound(r->times.begin(), r->times.end(), t - 1e-9);
      if (it == r->times.end() || std::abs(*it - t) > 1e-6) continue;
      sq += (r->true_positions[static_cast<size_t>(it - r->times.begin())] - poses[i].translation()).squaredNorm();
      ++matched;
    }
    r->slam.ate_keyframes_rmse_m = matched ? std::sqrt(sq / static_cast<double>(matched)) : 0.0;
  }

 private:
  const sim::World& world_;
  const MissionSpec& spec_;
  std::vector<Eigen::Vector3d> flown_;
  bool in_collision_ = false;
  double sq_flown_ = 0, sq_vo_ = 0;
};

double optimal_length(const sim::World& world, const MissionSpec& spec, const std::vector<Eigen::Vector3d>& goals) {
  // The reference: the same planner on the ground-truth world, leg by leg from the start. One
  // planner for all legs: loading the world (slab + obstacles, inflated) is the expensive part
  // on a large world, a new goal only restarts the search.
  planning::Planner reference(planner_options(spec));
  reference.set_goal(goals.front());
  reference.apply_changes(ground_slab(world, spec.map_resolution_m, 3.0));
  reference.apply_changes(ground_truth_cells(world, spec.map_resolution_m));
  Eigen::Vector3d from = spec.start;
  double length = 0;
  for (const auto& g : goals) {
    reference.set_goal(g);
    reference.update_start(from);
    const auto plan = reference.plan();
    if (!plan.has_path()) return 0;
    length += plan.length_m + (plan.start_used - from).norm();
    from = g;
  }
  return length;
}

std::vector<Eigen::Vector3d> path_from(const Eigen::Vector3d& position, const std::vector<Eigen::Vector3d>& path) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(path.size() + 1);
  out.push_back(position);
  out.insert(out.end(), path.begin(), path.end());
  return out;
}

double yaw_of(const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }

// Scoring, not control: the mission succeeds when the true position reaches the goal while the
// vehicle flies its last leg.
bool goal_reached_in_truth(const MissionSpec& spec, const GoalSequence& sequence, const Eigen::Vector3d& p_true) {
  return sequence.on_goal_leg() && !sequence.stalled() && (p_true - spec.goal).norm() < spec.goal_tolerance_m;
}

void record_targets(const GoalSequence& sequence, MissionResult* result) {
  result->targets = sequence.outcomes();
  result->stall_reason = sequence.describe_problem();
}

void run_lockstep(const MissionSpec& spec, const RunOptions& options, sim::StereoRenderer& renderer, Pipeline& pipeline,
                  Scorer& scorer, MissionResult& result) {
  Vehicle vehicle(spec.start, spec.start_yaw, spec.limits, spec.wind_mps);
  PathFollower follower(spec.follower);
  const double dt = 1.0 / spec.camera_rate_hz;
  const int max_steps = static_cast<int>(spec.max_time_s / dt);
  Progress progress("mission " + spec.name, static_cast<size_t>(max_steps), options.quiet);
  GoalSequence sequence = make_goal_sequence(spec);
  for (int k = 0; k < max_steps; ++k) {
    const double t = k * dt;
    const Eigen::Isometry3d T_map_base_true = vehicle.pose();
    const auto stamp = Clock::now();
    const sim::StereoFrame frame = renderer.render(T_map_base_true, t);
    const double render_ms = ms_since(stamp);
    const auto t0 = Clock::now();  // lockstep latency starts when the frame is there
    Perception p = pipeline.perceive(t, t0, frame, T_map_base_true);
    p.times.render_ms = render_ms;
    const Eigen::Vector3d p_est = p.T_map_base.translation();
    if (sequence.update(t, p_est) == GoalSequence::Event::kGoalStalled) break;
    const auto plan = pipeline.map_and_plan(p, p_est, sequence.index(), &p.times);
    if (plan.replanned) ++result.replans;
    if (plan.flyable) {
      follower.set_path(path_from(p_est, plan.path));
      result.last_path = plan.path;
    } else {
      follower.clear();  // hover: never fly a stale path
    }
    const auto tc = Clock::now();
    const VehicleCommand cmd = follower.command(p_est, yaw_of(p.T_map_base));
    p.times.control_ms = ms_since(tc);
    p.times.end_to_end_ms = ms_since(t0);
    result.steps.push_back(p.times);
    scorer.frame(p, &result);
    scorer.vehicle_at(T_map_base_true.translation(), t, &result);
    if (goal_reached_in_truth(spec, sequence, T_map_base_true.translation())) {
      sequence.goal_reached(t, p_est);
      result.reached_goal = true;
      result.flight_time_s = t;
      break;
    }
    vehicle.step(cmd, dt);
    result.flight_time_s = t + dt;
    progress.update(static_cast<size_t>(k + 1));
  }
  progress.finish();
  record_targets(sequence, &result);
}

// Real time: this thread is the world (vehicle dynamics on the wall clock, the camera at its
// rate); a front thread runs stereo depth || VO -> SLAM and the controller on every frame it can
// take, a back thread mapping and planning at the lower rate of RealtimeSettings. Each hand-over
// keeps only the newest item, so a slow stage drops stale frames instead of queueing latency
// (SLAM keyframes and loop corrections are never dropped between the stages: the map must hold
// every node's cloud). The back thread runs at a lower scheduling priority: on a shared machine
// the estimate the vehicle flies on matters more than a fresher map.
void run_realtime(const MissionSpec& spec, const RunOptions& options, sim::StereoRenderer& renderer,
                  Pipeline& pipeline, Scorer& scorer, MissionResult& result) {
  const double rate = options.realtime_rate_hz > 0 ? options.realtime_rate_hz : spec.camera_rate_hz;
  const double period = 1.0 / rate;
  const int map_every = spec.realtime.map_every_n_frames;
  // Without a fresh estimate for this long the vehicle hovers rather than flying blind.
  const double stale_after_s = std::max(0.5, 5.0 * period);
  RealtimeStats& rt = result.realtime;
  rt.enabled = true;
  rt.camera_rate_hz = rate;
  rt.map_every_n_frames = map_every;

  struct Captured {
    double t = 0;
    Clock::time_point stamp;
    double render_ms = 0;
    Eigen::Isometry3d T_map_base_true;
    sim::StereoFrame frame;
  };
  std::mutex m;
  std::condition_variable cv;
  std::optional<Captured> camera_slot;
  std::deque<Perception> map_queue;
  bool stop = false;
  std::exception_ptr failure;
  // Shared with the world thread under `m`.
  PathFollower follower(spec.follower);
  VehicleCommand command;
  double command_t = -1e9;  // image stamp of the estimate behind `command`
  GoalSequence sequence = make_goal_sequence(spec);
  Eigen::Vector3d latest_estimate = spec.start;

  auto fail = [&](std::exception_ptr e) {
    std::lock_guard<std::mutex> lock(m);
    if (!failure) failure = e;
    stop = true;
    cv.notify_all();
  };
  auto ordinary = [](const Perception& p) { return p.node < 0 && p.corrected_cameras.empty(); };

  std::thread front([&] {
    // A camera delivers its frames on time whatever the computer is doing; the simulated one
    // renders on the world thread at nice 0, so the pipeline (this thread +2, its VO worker
    // inherits it; the back stage +5) gets what the renderer leaves, never the reverse. Without
    // this the renderer slipped behind its period at 640x480 and the camera, not the pipeline,
    // set the frame rate. Failing to lower the priority is harmless.
    lower_thread_priority(2);
    try {
      int since_mapped = map_every;  // the first frame is mapped
      bool retarget = false;         // a new target: the next frame goes to the back stage at once
      for (;;) {
        Captured c;
        {
          std::unique_lock<std::mutex> lock(m);
          cv.wait(lock, [&] { return stop || camera_slot.has_value(); });
          if (stop) return;
          c = std::move(*camera_slot);
          camera_slot.reset();
        }
        const double wait_ms = ms_since(c.stamp) - c.render_ms;
        const bool forced = retarget;
        retarget = false;
        const bool mapper_takes_it = forced || since_mapped + 1 >= map_every;
        Perception p = pipeline.perceive(c.t, c.stamp, c.frame, c.T_map_base_true, mapper_takes_it);
        p.times.render_ms = c.render_ms;
        p.times.wait_ms = wait_ms;
        const auto tc = Clock::now();
        std::lock_guard<std::mutex> lock(m);
        if (p.dense) rt.depth.add(p.times.depth_done_ms);
        rt.odometry.add(p.times.odometry_done_ms);
        latest_estimate = p.T_map_base.translation();
        // A new target: the back stage plans to sequence.index() with the next frame (this one
        // may have no disparity), not up to map_every frames later.
        const GoalSequence::Event event = sequence.update(p.t, latest_estimate);
        retarget = event == GoalSequence::Event::kViaReached || event == GoalSequence::Event::kViaSkipped;
        command = follower.command(latest_estimate, yaw_of(p.T_map_base));
        command_t = p.t;
        p.times.control_ms = ms_since(tc);
        scorer.frame(p, &result);
        if (ordinary(p) && !forced && ++since_mapped < map_every) continue;  // not for the mapper (by design, not a drop)
        since_mapped = 0;
        ++rt.map_offered;
        // An ordinary frame still waiting for the back stage is superseded by this one.
        if (!map_queue.empty() && ordinary(map_queue.back())) {
          map_queue.pop_back();
          ++rt.map_dropped;
        }
        map_queue.push_back(std::move(p));
        cv.notify_all();
      }
    } catch (...) {
      fail(std::current_exception());
    }
  });

  std::thread back([&] {
    // Per-thread niceness (Linux: the calling thread only; the mapper's workers inherit it).
    // Failing to lower the priority is harmless, so the result is ignored.
    lower_thread_priority(5);
    try {
      for (;;) {
        // Everything queued at once: keyframes that piled up while this stage was busy are all
        // integrated (their clouds belong in the map), then one plan answers them together.
        std::deque<Perception> batch;
        Eigen::Vector3d start;
        size_t goal;
        {
          std::unique_lock<std::mutex> lock(m);
          cv.wait(lock, [&] { return stop || !map_queue.empty(); });
          if (stop) return;
          batch.swap(map_queue);
          start = latest_estimate;
          goal = sequence.index();
        }
        Pipeline::MapUpdate update;
        std::vector<StageTimes> times;
        for (const Perception& p : batch) {
          times.push_back(p.times);
          pipeline.integrate(p, &update, &times.back());
        }
        const auto plan = pipeline.plan(update, start, goal, batch.back().t, &times.back());
        std::lock_guard<std::mutex> lock(m);
        if (plan.replanned) ++result.replans;
        if (plan.flyable) {
          follower.set_path(path_from(latest_estimate, plan.path));
          result.last_path = plan.path;
        } else {
          follower.clear();
        }
        for (size_t i = 0; i < batch.size(); ++i) {
          times[i].end_to_end_ms = ms_since(batch[i].stamp);
          rt.mapping.add(times[i].mapping_done_ms);
          rt.planning.add(times[i].end_to_end_ms);
          result.steps.push_back(times[i]);
          ++rt.frames_processed;
        }
      }
    } catch (...) {
      fail(std::current_exception());
    }
  });

  Progress progress("mission " + spec.name + " (real time)", static_cast<size_t>(spec.max_time_s), options.quiet);
  auto fly = [&] {
    Vehicle vehicle(spec.start, spec.start_yaw, spec.limits, spec.wind_mps);
    const auto t0 = Clock::now();
    auto last = t0;
    double next_frame_t = 0;
    const double tick = std::min(0.01, period);
    for (;;) {
      const auto now = Clock::now();
      const double t = std::chrono::duration<double>(now - t0).count();
      VehicleCommand cmd;
      bool done = false;
      {
        std::lock_guard<std::mutex> lock(m);
        if (failure) break;
        if (t - command_t <= stale_after_s) cmd = command;
        else if (command_t > -1e9) rt.stale_hover_s += std::chrono::duration<double>(now - last).count();
      }
      vehicle.step(cmd, std::chrono::duration<double>(now - last).count());
      last = now;
      const Eigen::Isometry3d T_true = vehicle.pose();
      scorer.vehicle_at(T_true.translation(), t, &result);
      result.flight_time_s = t;
      {
        std::lock_guard<std::mutex> lock(m);
        if (goal_reached_in_truth(spec, sequence, T_true.translation())) {
          sequence.goal_reached(t, latest_estimate);
          result.reached_goal = done = true;
        }
        if (sequence.stalled()) done = true;
      }
      if (done || t > spec.max_time_s) break;
      if (t >= next_frame_t) {
        Captured c;
        c.t = t;
        c.stamp = now;
        c.T_map_base_true = T_true;
        c.frame = renderer.render(T_true, t);
        c.render_ms = ms_since(now);
        {
          std::lock_guard<std::mutex> lock(m);
          ++rt.frames_rendered;
          rt.render.add(c.render_ms);
          if (camera_slot) ++rt.camera_dropped;
          camera_slot = std::move(c);
        }
        cv.notify_all();
        // A render slower than the period delays the next frame (a camera cannot catch up).
        next_frame_t = std::max(next_frame_t + period, ms_since(t0) * 1e-3);
      }
      progress.update(static_cast<size_t>(t));
      std::this_thread::sleep_until(t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                                             std::min(next_frame_t, t + tick))));
    }
  };
  try {
    fly();
  } catch (...) {
    fail(std::current_exception());
  }
  {
    std::lock_guard<std::mutex> lock(m);
    stop = true;
  }
  cv.notify_all();
  front.join();
  back.join();
  // Frames still in a hand-over never reached the stage waiting for them (counted after the
  // joins: a frame in flight in the front stage is handed over before it stops).
  if (camera_slot) ++rt.camera_dropped;
  rt.map_dropped += static_cast<int>(map_queue.size());
  record_targets(sequence, &result);
  progress.finish();
  if (failure) std::rethrow_exception(failure);
  pipeline.finish_slam();
  pipeline.rethrow_slam_failure();
  pipeline.finish_mapping();
  rt.slam = pipeline.slam_stage();
  rt.slam_process_ms = pipeline.slam_ms();
  rt.frames_dropped = rt.camera_dropped + rt.map_dropped;
  rt.frames_expected = 1 + static_cast<int>(std::floor(result.flight_time_s * rate));
  const double expected = rt.frames_expected;
  rt.kept_up = rt.frames_rendered >= 0.95 * expected && rt.odometry.frames >= 0.95 * expected &&
               rt.mapping.frames >= 0.95 * rt.map_offered;
}

void write_outputs(const MissionSpec& spec, const MissionResult& result, const octomap_mapper::Mapper& mapper,
                   const std::string& out_dir) {
  std::filesystem::create_directories(out_dir);
  const std::string dir = out_dir + "/";
  std::ofstream(dir + "report.json") << result.to_json(spec).dump(2) << "\n";
  Trajectory est, gt;
  for (size_t i = 0; i < result.times.size(); ++i) {
    StampedPose a, b;
    a.t = b.t = result.times[i];
    a.T_world_body = Eigen::Translation3d(result.estimated_positions[i]) * result.estimated_orientations[i];
    b.T_world_body = Eigen::Translation3d(result.true_positions[i]) * result.true_orientations[i];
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

}  // namespace

MissionResult run_mission(const MissionSpec& spec, const RunOptions& options) {
  const auto wall0 = Clock::now();
  rusage usage0{};
  getrusage(RUSAGE_SELF, &usage0);
  const double cpu0 = process_cpu_s(usage0);
  MissionResult result;
  const sim::World world = sim::World::load(spec.world);
  const StereoCalibration calib = sim::default_sim_calibration(spec.image_width, spec.image_height,
                                                               spec.image_width == 640 ? 0.0 : 74.6);
  sim::RenderOptions ro;
  ro.max_range = 60.0;
  sim::StereoRenderer renderer(world, calib, ro);

  result.optimal_length_m = optimal_path_length(world, spec);

  const Eigen::Isometry3d T_map_start =
      Eigen::Translation3d(spec.start) * Eigen::AngleAxisd(spec.start_yaw, Eigen::Vector3d::UnitZ());
  Pipeline pipeline(spec, world, calib, T_map_start, spec.targets(), options.realtime);
  Scorer scorer(world, spec);
  if (options.realtime) run_realtime(spec, options, renderer, pipeline, scorer, result);
  else run_lockstep(spec, options, renderer, pipeline, scorer, result);
  if (pipeline.slam() && pipeline.slam()->num_nodes() > 0) pipeline.slam()->optimize();
  pipeline.reintegrate_final_graph();
  scorer.finish(pipeline.slam(), pipeline.optimizations(), pipeline.map_rebuilds(), &result);

  result.failure =
      judge(spec, result, result.true_positions.empty() ? spec.start : result.true_positions.back());
  result.passed = result.failure.empty();

  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  result.cpu_time_s = process_cpu_s(usage) - cpu0;  // this mission only (a suite flies several in one process)
  // The kernel keeps one high-water mark per process: in a suite, the largest mission so far.
  result.peak_rss_mb = static_cast<double>(usage.ru_maxrss) / 1024.0;
  result.wall_time_s = std::chrono::duration<double>(Clock::now() - wall0).count();
  if (!options.out_dir.empty()) write_outputs(spec, result, pipeline.mapper(), options.out_dir);
  return result;
}

GoalSequence make_goal_sequence(const MissionSpec& spec) {
  GoalSequenceOptions o;
  o.tolerance_m = spec.goal_tolerance_m;
  o.no_progress_timeout_s = spec.no_progress_timeout_s;
  return GoalSequence(spec.targets(), o);
}

std::string judge(const MissionSpec& spec, const MissionResult& r, const Eigen::Vector3d& final_true_position) {
  int via_skipped = 0;
  for (const auto& o : r.targets) via_skipped += o.state == TargetOutcome::State::kSkipped;
  const bool stalled = !r.targets.empty() && r.targets.back().state == TargetOutcome::State::kStalled;
  if (spec.pass.reach_goal && !r.reached_goal) {
    if (stalled) {  // the stall comes first in stall_reason: the true distance belongs to it
      const std::string truth = ", true position " + format_m((final_true_position - spec.goal).norm()) + " m from it";
      const size_t end = r.stall_reason.find("; ");
      return end == std::string::npos ? r.stall_reason + truth
                                      : r.stall_reason.substr(0, end) + truth + r.stall_reason.substr(end);
    }
    return "goal not reached within max_time_s" + (r.stall_reason.empty() ? std::string() : "; " + r.stall_reason);
  }
  if (via_skipped > spec.pass.max_via_skipped) return r.stall_reason;
  if (r.collisions > spec.pass.max_collisions) return "collisions";
  if (r.min_clearance_m < spec.pass.min_clearance_m)
    return "minimum clearance below " + std::to_string(spec.pass.min_clearance_m) + " m";
  return "";
}

double optimal_path_length(const sim::World& world, const MissionSpec& spec) {
  return optimal_length(world, spec, spec.targets());
}

}  // namespace kestrel::mission
