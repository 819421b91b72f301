// kestrel map info | convert | render
#include <opencv2/imgcodecs.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/octomap_mapper/map_io.h"
#include "kestrel/octomap_mapper/map_render.h"

namespace {

namespace km = kestrel::octomap_mapper;

std::string single_positional(const kestrel::cli::Args& args, const char* what) {
  if (args.positionals().size() != 1) throw kestrel::cli::UsageError(std::string("expected one ") + what);
  return args.positionals()[0];
}

int run_info(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const bool json = args.flag("json");
  args.reject_unknown();
  const std::string path = single_positional(args, "map file (.bt or .ot)");
  auto tree = km::load_map(path);
  nlohmann::json j = km::map_info(*tree);
  j["file"] = path;
  if (json) {
    std::cout << j.dump() << "\n";
    return kestrel::cli::kOk;
  }
  std::printf("%s\n  resolution   %.4f m\n  nodes        %zu\n  leaves       %zu (occupied %zu, free %zu)\n", path.c_str(),
              j["resolution_m"].get<double>(), j["nodes"].get<size_t>(), j["leaves"].get<size_t>(),
              j["occupied_leaves"].get<size_t>(), j["free_leaves"].get<size_t>());
  std::printf("  volume       occupied %.2f m^3, free %.2f m^3\n", j["occupied_volume_m3"].get<double>(),
              j["free_volume_m3"].get<double>());
  if (!j["bounds_min"].is_null())
    std::printf("  bounds       [%.2f %.2f %.2f] .. [%.2f %.2f %.2f] m\n", j["bounds_min"][0].get<double>(),
                j["bounds_min"][1].get<double>(), j["bounds_min"][2].get<double>(), j["bounds_max"][0].get<double>(),
                j["bounds_max"][1].get<double>(), j["bounds_max"][2].get<double>());
  std::printf("  memory       %.2f MB\n", j["memory_bytes"].get<double>() / 1e6);
  return kestrel::cli::kOk;
}

int run_convert(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv);
  args.reject_unknown();
  if (args.positionals().size() != 2) throw kestrel::cli::UsageError("expected IN and OUT map files");
  const std::string in = args.positionals()[0], out = args.positionals()[1];
  km::map_format_from_path(out);  // reject a bad output extension before loading
  auto tree = km::load_map(in);
  km::save_map(*tree, out);
  std::printf("%s -> %s (%zu leaves)\n", in.c_str(), out.c_str(), tree->getNumLeafNodes());
  return kestrel::cli::kOk;
}

/// Planned path: one point per line, "x,y,z" or "t,x,y,z" (comma or whitespace separated); a
/// non-numeric first line is a header; '#' lines are comments.
std::vector<Eigen::Vector3d> read_path_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw kestrel::InputError(path, "file", "cannot open");
  std::vector<Eigen::Vector3d> pts;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    for (char& c : line)
      if (c == ',' || c == ';' || c == '\t') c = ' ';
    std::istringstream ls(line);
    std::vector<double> v;
    std::string tok;
    bool numeric = true;
    while (ls >> tok) {
      char* end = nullptr;
      const double d = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0') {
        numeric = false;
        break;
      }
      v.push_back(d);
    }
    if (!numeric) {
      if (line_no == 1) continue;  // header
      throw kestrel::InputError(path, "path", "non-numeric value", line_no);
    }
    if (v.empty()) continue;
    if (v.size() != 3 && v.size() != 4) throw kestrel::InputError(path, "path", "expected 3 or 4 columns", line_no);
    const size_t o = v.size() - 3;
    const Eigen::Vector3d p(v[o], v[o + 1], v[o + 2]);
    if (!p.allFinite()) throw kestrel::InputError(path, "path", "non-finite coordinate", line_no);
    pts.push_back(p);
  }
  return pts;
}

int run_render(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"free", "no-grid", "json"});
  const std::string out = args.require("out");
  const std::string traj = args.get("trajectory");
  const std::string traj_format = args.get("trajectory-format", "tum");
  const std::string path = args.get("path");
  km::RenderOptions ro;
  ro.max_width = static_cast<int>(args.get_int("width", ro.max_width));
  ro.pixels_per_metre = args.get_double("ppm", 0.0);
  ro.draw_free = args.flag("free");
  ro.draw_grid = !args.flag("no-grid");
  const bool json = args.flag("json");
  args.reject_unknown();
  const std::string map = single_positional(args, "map file (.bt or .ot)");
  if (ro.max_width < 200) throw kestrel::cli::UsageError("--width must be >= 200");
  km::RenderOverlays ov;
  if (!traj.empty()) {
    kestrel::TrajectoryFormat fmt;
    try {
      fmt = kestrel::parse_trajectory_format(traj_format);
    } catch (const std::invalid_argument&) {
      throw kestrel::cli::UsageError("--trajectory-format must be tum, kitti or euroc");
    }
    for (const auto& p : kestrel::read_trajectory(traj, fmt)) ov.trajectory.push_back(p.T_world_body.translation());
  }
  if (!path.empty()) ov.path = read_path_csv(path);
  auto tree = km::load_map(map);
  const cv::Mat img = km::render_map(*tree, ov, ro);
  if (!cv::imwrite(out, img)) throw std::runtime_error("cannot write " + out);
  if (json) {
    nlohmann::json j{{"out", out}, {"width", img.cols}, {"height", img.rows},
                     {"trajectory_points", ov.trajectory.size()}, {"path_points", ov.path.size()}};
    std::cout << j.dump() << "\n";
  } else {
    std::printf("wrote %s (%dx%d): top view + side view of %s\n", out.c_str(), img.cols, img.rows, map.c_str());
  }
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("map info", "resolution, leaves, occupied/free counts, bounds and memory of a .bt/.ot map",
                         "kestrel map info MAP.bt|MAP.ot [--json]\n"
                         "  JSON keys: file, resolution_m, nodes, leaves, occupied_leaves, free_leaves,\n"
                         "  occupied_volume_m3, free_volume_m3, bounds_min, bounds_max, memory_bytes, leaves_per_depth\n",
                         run_info);
KESTREL_REGISTER_COMMAND("map convert", "convert an OctoMap between .bt (binary) and .ot (full)",
                         "kestrel map convert IN.bt|IN.ot OUT.bt|OUT.ot\n"
                         "  .bt keeps free/occupied only (max-likelihood); .ot keeps every log-odds value.\n"
                         "  The output is written atomically.\n",
                         run_convert);
KESTREL_REGISTER_COMMAND("map render", "top + side view picture of a map with trajectory/path overlays (PNG)",
                         "kestrel map render MAP.bt|MAP.ot --out map.png [--trajectory traj.tum "
                         "[--trajectory-format tum|kitti|euroc]]\n"
                         "                   [--path path.csv] [--width 1600] [--ppm PIXELS_PER_M] [--free] [--no-grid] "
                         "[--json]\n"
                         "  Occupied voxels coloured by height (jet), 1 m grid; trajectory red, path green.\n"
                         "  path.csv: one point per line, x,y,z or t,x,y,z (map frame, metres).\n",
                         run_render);
