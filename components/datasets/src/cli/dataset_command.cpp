// kestrel dataset info / check: what a dataset folder holds and whether every frame reads.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/common/log.h"
#include "kestrel/common/progress.h"
#include "kestrel/datasets/dataset.h"
#include "kestrel/datasets/euroc_writer.h"

namespace {

using kestrel::datasets::StereoSource;
using nlohmann::json;

struct Opened {
  std::string dir;
  std::unique_ptr<StereoSource> source;
};

Opened open_from_args(kestrel::cli::Args& args, kestrel::datasets::ErrorPolicy policy) {
  if (args.positionals().size() != 1) throw kestrel::cli::UsageError("expected exactly one dataset folder");
  kestrel::datasets::DatasetOptions o;
  o.format = args.get("format", "auto");
  if (o.format != "auto" && o.format != "euroc" && o.format != "kitti")
    throw kestrel::cli::UsageError("--format must be euroc or kitti");
  o.ground_truth_path = args.get("gt", "");
  o.on_error = policy;
  Opened out;
  out.dir = args.positionals()[0];
  out.source = kestrel::datasets::open_stereo_source(out.dir, o);
  return out;
}

json summary_json(const std::string& dir, const StereoSource& s) {
  const auto& st = s.stats();
  const auto& c = s.calibration();
  json j;
  j["dir"] = dir;
  j["format"] = s.format();
  j["frames"] = {{"left_rows", st.left_rows},          {"right_rows", st.right_rows},
                 {"paired", st.paired},                {"unpaired_left", st.unpaired_left},
                 {"unpaired_right", st.unpaired_right}, {"missing_files", st.missing_files},
                 {"missing_unpaired", st.missing_unpaired}, {"readable_pairs", s.size_hint()}};
  const double t0 = st.first_t_ns * 1e-9, t1 = st.last_t_ns * 1e-9;
  j["images"] = {{"first_t", t0}, {"last_t", t1}, {"duration_s", t1 - t0}};
  j["resolution"] = {c.width, c.height};
  j["calibration"] = {{"fx", c.fx},           {"fy", c.fy},       {"cx", c.cx},
                      {"cy", c.cy},           {"baseline_m", c.baseline_m},
                      {"rectified", c.rectified}, {"has_raw", c.has_raw}};
  if (c.has_raw) {
    j["calibration"]["left_K"] = c.left.K;
    j["calibration"]["left_D"] = c.left.D;
    j["calibration"]["right_K"] = c.right.K;
    j["calibration"]["right_D"] = c.right.D;
    j["calibration"]["T_left_to_right"] = c.T_left_to_right;
  }
  if (s.has_ground_truth()) {
    const auto& gt = s.ground_truth();
    j["ground_truth"] = {{"poses", gt.size()},
                         {"first_t", gt.front().t},
                         {"last_t", gt.back().t},
                         {"covers_images", gt.front().t <= t0 + 1e-3 && gt.back().t >= t1 - 1e-3}};
  } else {
    j["ground_truth"] = nullptr;
  }
  return j;
}

void print_summary(const json& j) {
  const auto& f = j["frames"];
  const auto& c = j["calibration"];
  std::printf("dataset     %s (%s)\n", j["dir"].get<std::string>().c_str(), j["format"].get<std::string>().c_str());
  std::printf("frames      left %zu, right %zu, paired %zu (readable %zu), unpaired left %zu / right %zu, "
              "missing images %zu (%zu of unpaired rows)\n",
              f["left_rows"].get<size_t>(), f["right_rows"].get<size_t>(), f["paired"].get<size_t>(),
              f["readable_pairs"].get<size_t>(), f["unpaired_left"].get<size_t>(), f["unpaired_right"].get<size_t>(),
              f["missing_files"].get<size_t>(), f["missing_unpaired"].get<size_t>());
  std::printf("images      %.6f .. %.6f s (%.3f s)\n", j["images"]["first_t"].get<double>(),
              j["images"]["last_t"].get<double>(), j["images"]["duration_s"].get<double>());
  std::printf("resolution  %dx%d\n", j["resolution"][0].get<int>(), j["resolution"][1].get<int>());
  std::printf("calibration fx %.3f fy %.3f cx %.3f cy %.3f px, baseline %.5f m, %s%s\n", c["fx"].get<double>(),
              c["fy"].get<double>(), c["cx"].get<double>(), c["cy"].get<double>(), c["baseline_m"].get<double>(),
              c["rectified"].get<bool>() ? "rectified" : "raw (needs rectification)",
              c["has_raw"].get<bool>() ? ", raw K/D per camera" : "");
  if (j["ground_truth"].is_null()) {
    std::printf("ground truth none (EuRoC: --gt FILE.tum|.csv; KITTI: --gt poses.txt)\n");
  } else {
    const auto& g = j["ground_truth"];
    std::printf("ground truth %zu poses, %.6f .. %.6f s, %s the image span\n", g["poses"].get<size_t>(),
                g["first_t"].get<double>(), g["last_t"].get<double>(),
                g["covers_images"].get<bool>() ? "covers" : "does NOT cover");
  }
}

int run_info(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const bool as_json = args.flag("json");
  Opened opened = open_from_args(args, kestrel::datasets::ErrorPolicy::kSkip);
  args.reject_unknown();
  const json j = summary_json(opened.dir, *opened.source);
  if (as_json) std::cout << j.dump(2) << "\n";
  else print_summary(j);
  return kestrel::cli::kOk;
}

int run_check(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json", "strict"});
  const bool as_json = args.flag("json");
  const bool strict = args.flag("strict");
  // Problems are printed by this command, not by the reader's warnings.
  if (!kestrel::log::enabled(kestrel::log::Level::kDebug)) kestrel::log::set_level(kestrel::log::Level::kError);
  Opened opened = open_from_args(args, kestrel::datasets::ErrorPolicy::kSkip);
  args.reject_unknown();
  StereoSource& source = *opened.source;
  kestrel::Progress progress("dataset check", source.size_hint(), as_json);
  const auto start = std::chrono::steady_clock::now();
  size_t frames = 0;
  while (auto sample = source.next()) progress.update(++frames);
  progress.finish();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const auto& st = source.stats();
  const bool failed = !st.problems.empty() || (strict && !st.notes.empty());
  json j = summary_json(opened.dir, source);
  j["frames_read"] = frames;
  j["problems"] = st.problems;
  j["notes"] = st.notes;
  j["seconds"] = seconds;
  j["pairs_per_second"] = seconds > 0 ? frames / seconds : 0.0;
  j["ok"] = !failed;
  if (as_json) {
    std::cout << j.dump(2) << "\n";
  } else {
    for (const auto& p : st.problems) std::printf("problem: %s\n", p.c_str());
    for (const auto& n : st.notes) std::printf("note:    %s\n", n.c_str());
    std::printf("%s: %zu pairs read in %.2f s (%.1f pairs/s), %zu problems, %zu notes\n",
                failed ? "FAILED" : "ok", frames, seconds, j["pairs_per_second"].get<double>(), st.problems.size(),
                st.notes.size());
  }
  return failed ? kestrel::cli::kBadInput : kestrel::cli::kOk;
}

int run_convert(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const bool as_json = args.flag("json");
  const std::string out = args.require("out");
  const long max_frames = args.get_int("frames", 0);
  if (max_frames < 0) throw kestrel::cli::UsageError("--frames must be >= 0 (0 = all)");
  const std::string policy = args.get("on-error", "stop");
  if (policy != "stop" && policy != "skip") throw kestrel::cli::UsageError("--on-error must be stop or skip");
  Opened opened = open_from_args(args, kestrel::datasets::parse_error_policy(policy));
  args.reject_unknown();
  StereoSource& source = *opened.source;
  kestrel::datasets::EurocWriter writer(out, source.calibration(), source.T_body_left());
  kestrel::Progress progress("dataset convert", source.size_hint(), as_json);
  while (auto sample = source.next()) {
    writer.write(*sample);
    progress.update(writer.frames_written());
    if (max_frames > 0 && writer.frames_written() >= static_cast<size_t>(max_frames)) break;
  }
  progress.finish();
  if (source.has_ground_truth()) writer.write_ground_truth(source.ground_truth());
  writer.close();
  if (source.error()) throw *source.error();
  json j = {{"source", opened.dir}, {"format", source.format()}, {"out", out},
            {"frames_written", writer.frames_written()}, {"skipped", source.stats().skipped},
            {"ground_truth_poses", source.ground_truth().size()}};
  if (as_json) std::cout << j.dump(2) << "\n";
  else std::printf("wrote %zu pairs (%s -> EuRoC) to %s%s\n", writer.frames_written(), source.format().c_str(),
                   out.c_str(), source.has_ground_truth() ? " with ground truth" : "");
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("dataset convert", "copy a KITTI/EuRoC dataset (or part) into EuRoC layout",
                         "kestrel dataset convert SRC --out DIR [--format euroc|kitti] [--gt FILE] [--frames N]\n"
                         "                        [--on-error stop|skip] [--json]\n"
                         "  writes mav0/cam{0,1}/{data.csv,data/*.png,sensor.yaml}, ground truth as\n"
                         "  mav0/state_groundtruth_estimate0/data.csv and calib.yaml for rectified input",
                         run_convert);
KESTREL_REGISTER_COMMAND("dataset info", "frames, pairing, resolution, calibration and ground truth of a dataset",
                         "kestrel dataset info DIR [--format euroc|kitti] [--gt FILE] [--json]\n"
                         "  DIR     EuRoC ASL folder (mav0/...) or KITTI odometry sequence (image_0/, times.txt)\n"
                         "  --gt    EuRoC: TUM (.txt/.tum) or EuRoC (.csv) ground truth; KITTI: poses file\n"
                         "  --json  one JSON object on stdout (keys: dir, format, frames, images, resolution,\n"
                         "          calibration, ground_truth)",
                         run_info);
KESTREL_REGISTER_COMMAND("dataset check", "decode every frame of a dataset and report every problem (exit 3 if any)",
                         "kestrel dataset check DIR [--format euroc|kitti] [--gt FILE] [--strict] [--json]\n"
                         "  reads every pair (skip policy), prints each problem with its file name;\n"
                         "  notes (e.g. missing images of rows that have no partner camera) are harmless\n"
                         "  unless --strict. Exit 0 = clean, 3 = problems found.\n"
                         "  --json adds frames_read, problems[], notes[], seconds, pairs_per_second, ok",
                         run_check);
