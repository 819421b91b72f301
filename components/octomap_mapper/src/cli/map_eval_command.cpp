// kestrel map eval --world W|all: rendered stereo -> Kestrel stereo depth -> mapper along the world's
// trajectory, scored against the simulator's exact geometry (sim_map_evaluation.h).
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <memory>

#include "kestrel/common/cli.h"
#include "kestrel/common/progress.h"
#include "kestrel/octomap_mapper/map_io.h"
#include "kestrel/octomap_mapper/sim_map_evaluation.h"
#include "kestrel/stereo_sim/world.h"

namespace {

namespace km = kestrel::octomap_mapper;

nlohmann::json to_json(const km::SimMapEvalResult& r, bool has_people) {
  nlohmann::json j = {{"world", r.world},
                      {"frames", r.frames},
                      {"duration_s", r.duration_s},
                      {"points", r.points},
                      {"free_rays", r.free_rays},
                      {"map_occupied_voxels", r.map_occupied},
                      {"true_positive", r.true_positive},
                      {"precision", r.precision},
                      {"gt_surface_voxels_seen", r.gt_surface_voxels},
                      {"recalled", r.recalled},
                      {"recall", r.recall},
                      {"gt_textureless_voxels", r.gt_textureless_voxels},
                      {"recalled_textureless", r.recalled_textureless},
                      {"recall_textured", r.recall_textured},
                      {"seconds", {{"render", r.render_s}, {"depth", r.depth_s}, {"map", r.map_s}, {"truth", r.truth_s}}}};
  if (has_people) {
    const km::ClearingStats& c = r.clearing;
    j["clearing"] = {{"person_voxels", c.person_voxels},
                     {"checked", c.checked},
                     {"cleared", c.cleared},
                     {"not_cleared", c.not_cleared},
                     {"max_updates_to_clear", c.max_updates_to_clear},
                     {"max_pending_updates", c.max_pending_updates},
                     {"histogram", c.histogram},
                     {"rehit_by_stereo", c.rehit},
                     {"max_updates_without_rehit", c.max_updates_without_rehit},
                     {"max_pending_without_rehit", c.max_pending_without_rehit},
                     {"textureless_checked", c.textureless_checked},
                     {"textureless_cleared", c.textureless_cleared},
                     {"textureless_max_updates", c.textureless_max_updates}};
  }
  return j;
}

void print_text(const km::SimMapEvalResult& r, bool has_people) {
  std::printf("%-14s %3zu frames %5.1f s  precision %.3f (%zu/%zu)  recall %.3f (%zu/%zu seen within range)  "
              "recall without textureless surfaces %.3f (%zu/%zu textureless voxels recalled)\n",
              r.world.c_str(), r.frames, r.duration_s, r.precision, r.true_positive, r.map_occupied, r.recall,
              r.recalled, r.gt_surface_voxels, r.recall_textured, r.recalled_textureless, r.gt_textureless_voxels);
  if (!has_people) return;
  const km::ClearingStats& c = r.clearing;
  std::printf("  people: %zu voxels occupied by a person; %zu checked after the person left: %zu cleared "
              "(max %d clear-view updates), %zu still occupied (max %d updates)\n",
              c.person_voxels, c.checked, c.cleared, c.max_updates_to_clear, c.not_cleared, c.max_pending_updates);
  std::printf("  %zu re-hit by stereo endpoints after the person left; without re-hit: max %d updates to clear, "
              "max %d updates still occupied\n",
              c.rehit, c.max_updates_without_rehit, c.max_pending_without_rehit);
  std::printf("  textureless/empty background: %zu checked, %zu cleared, max %d updates\n", c.textureless_checked,
              c.textureless_cleared, c.textureless_max_updates);
  std::printf("  updates-to-clear histogram:");
  for (size_t k = 0; k < c.histogram.size(); ++k) std::printf(" %zu:%zu", k, c.histogram[k]);
  std::printf("\n");
}

int run_eval(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const std::string world_arg = args.require("world");
  km::SimMapEvalOptions o;
  o.rate_hz = args.get_double("rate", o.rate_hz);
  o.max_duration_s = args.get_double("duration", o.max_duration_s);
  o.width = static_cast<int>(args.get_int("width", o.width));
  o.height = static_cast<int>(args.get_int("height", o.height));
  o.mapper.resolution = args.get_double("resolution", o.mapper.resolution);
  o.mapper.max_range = args.get_double("max-range", o.mapper.max_range);
  o.mapper.dynamic_clear_log_odds = args.get_double("dynamic-clear", o.mapper.dynamic_clear_log_odds);
  o.mapper.dynamic_clear_core_radius = args.get_double("core-radius", o.mapper.dynamic_clear_core_radius);
  o.mapper.dynamic_clear_max_hits = static_cast<int>(args.get_int("max-hits", o.mapper.dynamic_clear_max_hits));
  o.mapper.dynamic_clear_floor_hits =
      static_cast<int>(args.get_int("floor-hits", o.mapper.dynamic_clear_floor_hits));
  o.mapper.dynamic_clear_confident_hits =
      static_cast<int>(args.get_int("confident-hits", o.mapper.dynamic_clear_confident_hits));
  o.depth.cloud.free_ray_stride = static_cast<int>(args.get_int("free-ray-stride", o.depth.cloud.free_ray_stride));
  o.depth.cloud.free_ray_window_px =
      static_cast<int>(args.get_int("free-ray-window", o.depth.cloud.free_ray_window_px));
  o.depth.cloud.free_ray_margin_px = args.get_double("free-ray-margin-px", o.depth.cloud.free_ray_margin_px);
  o.depth.cloud.free_ray_margin_m = args.get_double("free-ray-margin", o.depth.cloud.free_ray_margin_m);
  o.render_threads = static_cast<int>(args.get_int("threads", 0));
  o.depth.disparity.uniqueness_ratio = static_cast<int>(args.get_int("uniqueness", o.depth.disparity.uniqueness_ratio));
  if (o.depth.disparity.uniqueness_ratio < -1) throw kestrel::cli::UsageError("--uniqueness must be >= -1");
  const std::string save_prefix = args.get("save");
  const bool json = args.flag("json");
  args.reject_unknown();
  if (!(o.rate_hz > 0)) throw kestrel::cli::UsageError("--rate must be > 0");
  if (o.width < 32 || o.height < 32) throw kestrel::cli::UsageError("--width/--height must be >= 32");
  if (!(o.mapper.max_range > 0)) throw kestrel::cli::UsageError("--max-range must be > 0");
  if (o.depth.cloud.free_ray_stride < 0) throw kestrel::cli::UsageError("--free-ray-stride must be >= 0");
  if (o.depth.cloud.free_ray_window_px < 0) throw kestrel::cli::UsageError("--free-ray-window must be >= 0");
  if (!(o.depth.cloud.free_ray_margin_px >= 0) || !(o.depth.cloud.free_ray_margin_m >= 0))
    throw kestrel::cli::UsageError("--free-ray-margin-px/--free-ray-margin must be >= 0");

  const std::vector<std::string> worlds =
      world_arg == "all" ? kestrel::sim::shipped_worlds() : std::vector<std::string>{world_arg};
  nlohmann::json out = nlohmann::json::array();
  for (const std::string& name : worlds) {
    const kestrel::sim::World world = kestrel::sim::World::load(kestrel::sim::resolve_world_path(name));
    std::unique_ptr<kestrel::Progress> progress;  // the frame count is known once the trajectory is built
    const km::SimMapEvalResult r = km::evaluate_sim_map(world, o, [&](size_t done, size_t total) {
      if (!progress) progress = std::make_unique<kestrel::Progress>("map eval " + world.name(), total, json);
      progress->update(done);
    });
    if (progress) progress->finish();
    const bool has_people = !world.people().empty();
    if (!save_prefix.empty()) km::save_map(*r.map, save_prefix + world.name() + ".ot");
    if (json)
      out.push_back(to_json(r, has_people));
    else
      print_text(r, has_people);
  }
  if (json) {
    nlohmann::json j = {{"rate_hz", o.rate_hz},
                        {"max_duration_s", o.max_duration_s},
                        {"width", o.width},
                        {"height", o.height},
                        {"resolution", o.mapper.resolution},
                        {"max_range", o.mapper.max_range},
                        {"free_ray_stride", o.depth.cloud.free_ray_stride},
                        {"free_ray_window_px", o.depth.cloud.free_ray_window_px},
                        {"free_ray_margin_px", o.depth.cloud.free_ray_margin_px},
                        {"free_ray_margin_m", o.depth.cloud.free_ray_margin_m},
                        {"uniqueness_ratio", o.depth.disparity.effective_uniqueness()},
                        {"worlds", out}};
    std::cout << j.dump(2) << std::endl;
  }
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND(
    "map eval", "map a simulated world from rendered stereo and score it against ground truth",
    "kestrel map eval --world NAME|PATH|all [--rate 5] [--duration S (whole trajectory)] [--width 640] [--height 480]\n"
    "                 [--resolution 0.1] [--max-range 7] [--dynamic-clear -2] [--core-radius R]\n"
    "                 [--max-hits 16] [--floor-hits 4] [--confident-hits 16] [--free-ray-stride 4]\n"
    "                 [--free-ray-window 8] [--free-ray-margin-px 1] [--free-ray-margin 0.1]\n"
    "                 [--uniqueness 15] [--threads N] [--save PREFIX] [--json]\n"
    "  Renders the world's trajectory (stereo_sim), computes SGM depth + free rays (stereo_depth), maps them\n"
    "  and reports precision (occupied voxels with static ground truth within one voxel), recall of static\n"
    "  surface voxels seen within max range, and for worlds with people the clearing of person voxels\n"
    "  (clear-view map updates until free/unknown). --save writes PREFIX<world>.ot.",
    run_eval);
