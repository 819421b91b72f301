// kestrel sim render | sequence | worlds | gallery
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/common/progress.h"
#include "kestrel/stereo_sim/image_io.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/sequence_writer.h"
#include "kestrel/stereo_sim/world.h"
#include "sim_cli_common.h"

namespace fs = std::filesystem;
using kestrel::cli::Args;
using kestrel::cli::UsageError;

namespace kestrel::sim::cli_common {

StereoCalibration calibration_from_args(const Args& args) {
  if (args.has("calib")) return StereoCalibration::load(args.get("calib"));
  const long w = args.get_int("width", 640), h = args.get_int("height", 480);
  if (w < 8 || h < 8 || w > 8192 || h > 8192) throw UsageError("--width/--height must be in [8, 8192]");
  const double fov = args.get_double("fov", 0.0);
  if (fov < 0.0 || fov >= 179.0) throw UsageError("--fov must be in (0, 179) degrees");
  StereoCalibration c = default_sim_calibration(static_cast<int>(w), static_cast<int>(h), fov);
  if (args.has("baseline")) {
    c.baseline_m = args.get_double("baseline", 0.23);
    if (!(c.baseline_m > 0.0)) throw UsageError("--baseline must be > 0");
    c.fill_rectified_projections();
  }
  return c;
}

RenderOptions render_options_from_args(const Args& args) {
  RenderOptions o;
  o.threads = static_cast<int>(args.get_int("threads", 0));
  o.rgb = args.flag("rgb");
  o.noise_sigma = args.get_double("noise", 0.0);
  o.noise_seed = static_cast<uint64_t>(args.get_int("seed", 0));
  o.gain = args.get_double("gain", 1.0);
  if (o.noise_sigma < 0.0 || !std::isfinite(o.noise_sigma)) throw UsageError("--noise must be >= 0");
  if (!(o.gain > 0.0) || !std::isfinite(o.gain)) throw UsageError("--gain must be > 0");
  if (o.threads < 0) throw UsageError("--threads must be >= 0");
  return o;
}

std::vector<std::string> world_names_from_args(const Args& args) {
  if (!args.has("worlds")) return shipped_worlds();
  std::vector<std::string> names;
  const std::string list = args.get("worlds");
  for (size_t pos = 0; pos <= list.size();) {
    const size_t comma = std::min(list.find(',', pos), list.size());
    if (comma > pos) names.push_back(list.substr(pos, comma - pos));
    pos = comma + 1;
  }
  if (names.empty()) throw UsageError("--worlds needs a comma-separated list of world names");
  return names;
}

}  // namespace kestrel::sim::cli_common

namespace {

using namespace kestrel;
using namespace kestrel::sim;
using namespace kestrel::sim::cli_common;

void make_dir(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError(dir, "--out", "cannot create directory: " + ec.message());
}

void write_frame_files(const std::string& dir, const StereoFrame& f, const StereoCalibration& calib) {
  write_png((fs::path(dir) / "left.png").string(), f.left);
  write_png((fs::path(dir) / "right.png").string(), f.right);
  if (!f.left_rgb.empty()) {
    write_png((fs::path(dir) / "left_rgb.png").string(), f.left_rgb);
    write_png((fs::path(dir) / "right_rgb.png").string(), f.right_rgb);
  }
  write_pfm((fs::path(dir) / "depth.pfm").string(), f.depth);
  write_png((fs::path(dir) / "depth.png").string(), depth_to_mm16(f.depth));
  write_png((fs::path(dir) / "depth_colour.png").string(), depth_false_colour(f.depth));
  calib.save((fs::path(dir) / "calib.yaml").string());
}

int run_render(const std::vector<std::string>& argv) {
  Args args(argv, {"json", "rgb"});
  const std::string world_arg = args.require("world");
  const std::string out = args.require("out");
  const std::vector<double> pose = args.get_doubles("pose", 6);
  const double t = args.get_double("time", 0.0);
  for (double v : pose)
    if (!std::isfinite(v)) throw UsageError("--pose values must be finite");
  if (!std::isfinite(t)) throw UsageError("--time must be finite");
  const StereoCalibration calib = calibration_from_args(args);
  const RenderOptions options = render_options_from_args(args);
  const bool json = args.flag("json");
  args.reject_unknown();

  const World world = World::load(resolve_world_path(world_arg));
  StereoRenderer renderer(world, calib, options);
  constexpr double kDeg = M_PI / 180.0;
  const Eigen::Isometry3d T =
      pose_from_xyz_ypr(Eigen::Vector3d(pose[0], pose[1], pose[2]), pose[5] * kDeg, pose[4] * kDeg, pose[3] * kDeg);
  const auto t0 = std::chrono::steady_clock::now();
  const StereoFrame frame = renderer.render(T, t);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  make_dir(out);
  write_frame_files(out, frame, calib);
  {
    std::ofstream pf((fs::path(out) / "pose.txt").string());
    const Eigen::Quaterniond q(T.linear());
    pf << std::setprecision(9);
    pf << "# T_map_camera of the left camera (body-aligned: x forward, y left, z up), map frame, metres\n";
    pf << "world: " << world.name() << "\n";
    pf << "time: " << t << "\n";
    pf << "xyz_rpy_deg: " << pose[0] << ' ' << pose[1] << ' ' << pose[2] << ' ' << pose[3] << ' ' << pose[4] << ' '
       << pose[5] << "\n";
    pf << "tum: " << t << ' ' << pose[0] << ' ' << pose[1] << ' ' << pose[2] << ' ' << q.x() << ' ' << q.y() << ' '
       << q.z() << ' ' << q.w() << "\n";
    pf << "matrix:";
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) pf << ' ' << T.matrix()(r, c);
    pf << "\n";
    if (!pf) throw InputError(out + "/pose.txt", "", "write failed");
  }
  size_t valid = 0;
  for (int r = 0; r < frame.depth.rows; ++r)
    for (int c = 0; c < frame.depth.cols; ++c) valid += std::isfinite(frame.depth.at<float>(r, c)) ? 1 : 0;
  const double valid_fraction = static_cast<double>(valid) / frame.depth.total();
  if (json) {
    nlohmann::json j{{"world", world.name()}, {"out", out}, {"render_ms", ms},
                     {"valid_depth_fraction", valid_fraction}, {"mode", trace_mode_name(options.mode)},
                     {"embree_native_width", renderer.embree_native_width()}};
    std::cout << j.dump() << std::endl;
  } else {
    std::cout << "rendered " << world.name() << " in " << std::fixed << std::setprecision(1) << ms << " ms, "
              << std::setprecision(1) << 100.0 * valid_fraction << "% pixels with depth -> " << out << "\n";
  }
  return kestrel::cli::kOk;
}

int run_sequence(const std::vector<std::string>& argv) {
  Args args(argv, {"json", "rgb"});
  const std::string world_arg = args.require("world");
  const std::string out = args.require("out");
  const std::string traj_file = args.get("trajectory", "");
  SequenceOptions seq;
  seq.rate_hz = args.get_double("rate", 20.0);
  seq.duration_s = args.get_double("duration", -1.0);
  seq.start_ns = args.get_int("start-ns", seq.start_ns);
  if (!(seq.rate_hz > 0.0) || seq.rate_hz > 1000.0) throw UsageError("--rate must be in (0, 1000]");
  if (seq.start_ns < 0) throw UsageError("--start-ns must be >= 0");
  const StereoCalibration calib = calibration_from_args(args);
  const RenderOptions options = render_options_from_args(args);
  const bool json = args.flag("json");
  args.reject_unknown();

  const std::string world_path = resolve_world_path(world_arg);
  const World world = World::load(world_path);
  TrajectorySpec spec = traj_file.empty() ? world.trajectory() : load_trajectory_file(traj_file);
  if (spec.waypoints.size() < 2)
    throw InputError(traj_file.empty() ? world_path : traj_file, "trajectory", "no trajectory with >= 2 waypoints");
  const ScriptedTrajectory trajectory(spec);
  StereoRenderer renderer(world, calib, options);
  const size_t total = static_cast<size_t>(std::floor(
                           (seq.duration_s > 0 ? std::min(seq.duration_s, trajectory.duration()) : trajectory.duration()) *
                               seq.rate_hz +
                           1e-9)) +
                       1;
  Progress progress("sim sequence " + world.name(), total, json);
  const auto t0 = std::chrono::steady_clock::now();
  const SequenceSummary summary =
      write_euroc_sequence(trajectory, renderer, out, seq, [&](size_t done, size_t) { progress.update(done); });
  progress.finish();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (json) {
    nlohmann::json j{{"world", world.name()}, {"out", out}, {"frames", summary.frames},
                     {"duration_s", summary.duration_s}, {"path_length_m", summary.path_length_m},
                     {"rate_hz", seq.rate_hz}, {"wall_s", s}};
    std::cout << j.dump() << std::endl;
  } else {
    std::cout << "wrote " << summary.frames << " stereo frames (" << std::fixed << std::setprecision(1)
              << summary.duration_s << " s, " << summary.path_length_m << " m) of " << world.name() << " to " << out
              << " in EuRoC layout (" << s << " s)\n";
  }
  return kestrel::cli::kOk;
}

int run_worlds(const std::vector<std::string>& argv) {
  Args args(argv, {"json"});
  const bool json = args.flag("json");
  args.reject_unknown();
  nlohmann::json list = nlohmann::json::array();
  for (const std::string& name : shipped_worlds()) {
    const World w = World::load(resolve_world_path(name));
    const Eigen::AlignedBox3d b = w.bounds();
    nlohmann::json entry{{"name", name},
                         {"description", w.description()},
                         {"objects", w.objects().size()},
                         {"primitives", w.static_primitives().size()},
                         {"people", w.people().size()},
                         {"bounds_min", {b.min().x(), b.min().y(), b.min().z()}},
                         {"bounds_max", {b.max().x(), b.max().y(), b.max().z()}},
                         {"start", {w.start().x(), w.start().y(), w.start().z()}},
                         {"goal", {w.goal().x(), w.goal().y(), w.goal().z()}}};
    if (w.trajectory().waypoints.size() >= 2) {
      const ScriptedTrajectory traj(w.trajectory());
      entry["trajectory_length_m"] = traj.length();
      entry["trajectory_duration_s"] = traj.duration();
    }
    list.push_back(entry);
  }
  if (json) {
    std::cout << nlohmann::json{{"worlds_dir", worlds_directory()}, {"worlds", list}}.dump() << std::endl;
    return kestrel::cli::kOk;
  }
  std::cout << "worlds in " << worlds_directory() << ":\n";
  for (const auto& e : list) {
    std::cout << "  " << std::left << std::setw(16) << e["name"].get<std::string>() << std::right << std::setw(3)
              << e["objects"].get<size_t>() << " objects " << std::setw(2) << e["people"].get<size_t>() << " people";
    if (e.contains("trajectory_length_m"))
      std::cout << "  trajectory " << std::fixed << std::setprecision(1) << e["trajectory_length_m"].get<double>()
                << " m";
    std::cout << "  " << e["description"].get<std::string>() << "\n";
  }
  return kestrel::cli::kOk;
}

int run_gallery(const std::vector<std::string>& argv) {
  Args args(argv, {"json", "rgb"});
  const std::string out = args.require("out");
  const double scale = args.get_double("scale", 0.5);
  const double t = args.get_double("time", 2.0);
  const std::vector<std::string> names = world_names_from_args(args);
  if (!(scale > 0.05 && scale <= 1.0)) throw UsageError("--scale must be in (0.05, 1]");
  const StereoCalibration calib = calibration_from_args(args);
  const RenderOptions options = render_options_from_args(args);
  args.reject_unknown();
  make_dir(out);
  for (const std::string& name : names) {
    const World world = World::load(resolve_world_path(name));
    StereoRenderer renderer(world, calib, options);
    const Eigen::Isometry3d T = pose_from_xyz_ypr(world.start(), world.start_yaw());
    const StereoFrame f = renderer.render(T, t);
    const auto small = [&](const cv::Mat& img, int interp) {
      cv::Mat s;
      cv::resize(img, s, cv::Size(), scale, scale, interp);
      return s;
    };
    const std::string base = (fs::path(out) / name).string();
    write_png(base + "_left.png", small(options.rgb ? f.left_rgb : f.left, cv::INTER_AREA), 9);
    write_png(base + "_right.png", small(options.rgb ? f.right_rgb : f.right, cv::INTER_AREA), 9);
    write_png(base + "_depth.png", small(depth_false_colour(f.depth), cv::INTER_NEAREST), 9);
    std::cout << "wrote " << base << "_{left,right,depth}.png\n";
  }
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("sim render", "render one synthetic stereo pair + exact depth",
                         "kestrel sim render --world W --pose x,y,z,roll,pitch,yaw [--time T] --out DIR [--json]\n"
                         "  W is a shipped world name (see `kestrel sim worlds`) or a world YAML path.\n"
                         "  --pose: left camera in the map frame, metres and DEGREES (body-aligned camera:\n"
                         "          x forward, y left, z up; yaw about z, pitch about y (+ = nose down), roll about x)\n"
                         "  --time T: simulation time in s (moves the people; default 0)\n"
                         "  writes left.png right.png depth.pfm (float32 m, +inf = sky) depth.png (uint16 mm,\n"
                         "  0 = none) depth_colour.png calib.yaml pose.txt\n" KESTREL_SIM_CAMERA_OPTIONS,
                         run_render);
KESTREL_REGISTER_COMMAND("sim sequence", "render a stereo sequence in EuRoC ASL layout",
                         "kestrel sim sequence --world W [--trajectory T.yaml] [--rate 20] [--duration S]\n"
                         "                     [--start-ns N] --out DIR [--json]\n"
                         "  default trajectory: the world's `trajectory:`; writes mav0/cam0, mav0/cam1,\n"
                         "  mav0/state_groundtruth_estimate0, groundtruth.tum and calib.yaml under DIR\n" KESTREL_SIM_CAMERA_OPTIONS,
                         run_sequence);
KESTREL_REGISTER_COMMAND("sim worlds", "list the shipped synthetic worlds",
                         "kestrel sim worlds [--json]\n  lists config/worlds/*.yaml ($KESTREL_WORLDS_DIR overrides)\n",
                         run_worlds);
KESTREL_REGISTER_COMMAND("sim gallery", "render preview images of worlds (docs/images/sim)",
                         "kestrel sim gallery --out DIR [--worlds a,b] [--scale 0.5] [--time 2] [--rgb]\n"
                         "  renders each world from its start pose and writes <world>_left/_right/_depth.png\n",
                         run_gallery);
