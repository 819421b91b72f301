// kestrel eval disparity: accuracy and speed of a Kestrel matcher vs OpenCV StereoBM/StereoSGBM.
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/stereo_depth/disparity.h"
#include "kestrel/stereo_depth/evaluation.h"
#include "kestrel/stereo_depth/image_io.h"
#include "matcher_args.h"

namespace {

namespace ks = kestrel::stereo;

struct Row {
  std::string name;
  ks::DisparityErrors err;
  double ms_1t = 0, ms_1t_wall = 0, ms_2t = 0;
};

void apply(Row* r, const ks::cli::ThreadTimings& t) {
  r->ms_1t = t.ms_1t;
  r->ms_1t_wall = t.ms_1t_wall;
  r->ms_2t = t.ms_2t;
}

nlohmann::json to_json(const Row& r) {
  return {{"name", r.name},         {"bad1", r.err.bad1},
          {"bad2", r.err.bad2},     {"bad4", r.err.bad4},
          {"avg_abs_error", r.err.avg_abs_error}, {"density", r.err.density},
          {"evaluated_pixels", r.err.evaluated},  {"ms_1t_cpu", r.ms_1t},
          {"ms_1t_wall", r.ms_1t_wall}, {"ms_2t_wall", r.ms_2t}};
}

int run_eval(const std::vector<std::string>& argv) {
  std::vector<std::string> flags = ks::cli::matcher_flags();
  flags.insert(flags.end(), {"json", "no-baseline"});
  kestrel::cli::Args args(argv, flags);
  const std::string lp = args.require("left"), rp = args.require("right"), gp = args.require("gt");
  const double gt_scale = args.get_double("gt-scale", 0.0);
  const std::string mask_path = args.get("mask");
  const int runs = static_cast<int>(args.get_int("runs", 5));
  const double scale = args.get_double("scale", 1.0);
  const int cv_bm_block = static_cast<int>(args.get_int("cv-bm-block", 0));
  const int cv_sgbm_block = static_cast<int>(args.get_int("cv-sgbm-block", 5));
  const std::string cv_sgbm_mode = args.get("cv-sgbm-mode", "sgbm");
  const bool json = args.flag("json"), baseline = !args.flag("no-baseline");
  ks::DisparityOptions o = ks::cli::read_matcher_options(args);
  args.reject_unknown();
  if (runs < 5) throw kestrel::cli::UsageError("--runs must be >= 5 (medians of at least 5 runs)");
  if (!(scale > 0.05 && scale <= 1.0)) throw kestrel::cli::UsageError("--scale must be in (0.05, 1]");
  if (cv_sgbm_mode != "sgbm" && cv_sgbm_mode != "hh") throw kestrel::cli::UsageError("--cv-sgbm-mode sgbm|hh");
  cv::Mat left = ks::load_gray(lp), right = ks::load_gray(rp);
  cv::Mat gt = ks::load_ground_truth(gp, gt_scale);
  cv::Mat mask;
  if (!mask_path.empty()) mask = ks::load_gray(mask_path);
  if (right.size() != left.size()) throw kestrel::InputError(rp, "", "size differs from the left image");
  if (gt.size() != left.size()) throw kestrel::InputError(gp, "", "ground truth size differs from the left image");
  if (!mask.empty() && mask.size() != left.size()) throw kestrel::InputError(mask_path, "", "mask size differs");
  if (scale != 1.0) {
    // Down-sampling divides disparities by the same factor; GT and mask use nearest neighbour
    // so unknown pixels stay unknown.
    const cv::Size s(static_cast<int>(std::lround(left.cols * scale)), static_cast<int>(std::lround(left.rows * scale)));
    cv::resize(left, left, s, 0, 0, cv::INTER_AREA);
    cv::resize(right, right, s, 0, 0, cv::INTER_AREA);
    cv::resize(gt, gt, s, 0, 0, cv::INTER_NEAREST);
    gt *= scale;
    if (!mask.empty()) cv::resize(mask, mask, s, 0, 0, cv::INTER_NEAREST);
  }
  const int prev_threads = cv::getNumThreads();
  std::vector<Row> rows;
  {
    ks::DisparityOptions o1 = o;
    o1.threads = 1;
    Row r{"kestrel-" + ks::method_name(o.method)};
    cv::setNumThreads(1);
    r.err = ks::evaluate_disparity(ks::DisparityMatcher(o1).compute(left, right), gt, mask);
    apply(&r, ks::cli::time_kestrel(runs, o, left, right));
    rows.push_back(r);
  }
  if (baseline) {
    const int bm_block = cv_bm_block > 0 ? cv_bm_block : o.block_size;
    const bool hh = cv_sgbm_mode == "hh";
    for (int which = 0; which < 2; ++which) {
      Row r{which == 0 ? "opencv-stereobm" : std::string("opencv-stereosgbm") + (hh ? "-hh" : "")};
      auto fn = [&] {
        return which == 0 ? ks::cli::opencv_bm(left, right, o, bm_block)
                          : ks::cli::opencv_sgbm(left, right, o, cv_sgbm_block, hh);
      };
      cv::setNumThreads(1);
      r.err = ks::evaluate_disparity(fn(), gt, mask);
      apply(&r, ks::cli::time_opencv(runs, fn));
      rows.push_back(r);
    }
  }
  cv::setNumThreads(prev_threads);
  const ks::DisparityMatcher probe(o);
  if (json) {
    nlohmann::json j;
    j["left"] = lp;
    j["gt"] = gp;
    j["width"] = left.cols;
    j["height"] = left.rows;
    double gt_min = 0, gt_max = 0;
    cv::Mat valid = gt == gt;  // false for NaN
    cv::minMaxLoc(gt, &gt_min, &gt_max, nullptr, nullptr, valid);
    j["gt_max_disparity"] = gt_max;
    j["min_disparity"] = o.min_disparity;
    j["max_disparity"] = o.max_disparity;
    j["simd"] = probe.simd_path();
    j["runs"] = runs;
    j["results"] = nlohmann::json::array();
    for (const auto& r : rows) j["results"].push_back(to_json(r));
    if (rows.size() == 3) {
      j["speedup_vs_stereobm_1t"] = rows[1].ms_1t / rows[0].ms_1t;
      j["speedup_vs_stereosgbm_1t"] = rows[2].ms_1t / rows[0].ms_1t;
    }
    std::cout << j.dump() << "\n";
  } else {
    std::printf("%s  %dx%d  disparities [%d, %d)  simd %s  (bad-N: %% of %s GT pixels wrong by > N px or missing)\n",
                lp.c_str(), left.cols, left.rows, o.min_disparity, o.max_disparity, probe.simd_path().c_str(),
                mask.empty() ? "all" : "non-occluded");
    std::printf("%-24s %7s %7s %7s %8s %8s %10s %10s %10s\n", "method", "bad1", "bad2", "bad4", "avgerr", "density",
                "1t cpu ms", "1t wall ms", "2t wall ms");
    for (const auto& r : rows)
      std::printf("%-24s %7.2f %7.2f %7.2f %8.3f %8.2f %10.2f %10.2f %10.2f\n", r.name.c_str(), r.err.bad1,
                  r.err.bad2, r.err.bad4, r.err.avg_abs_error, r.err.density, r.ms_1t, r.ms_1t_wall, r.ms_2t);
    if (rows.size() == 3)
      std::printf("speed-up (1t cpu): %.2fx vs StereoBM, %.2fx vs StereoSGBM\n", rows[1].ms_1t / rows[0].ms_1t,
                  rows[2].ms_1t / rows[0].ms_1t);
  }
  return kestrel::cli::kOk;
}

const std::string kUsage = std::string(
    "kestrel eval disparity --left L --right R --gt GT [--gt-scale S] [--mask nonocc.png] [--scale F]\n"
    "                       [--runs N>=5] [--cv-bm-block N] [--cv-sgbm-block N (5)] [--cv-sgbm-mode sgbm|hh]\n"
    "                       [--no-baseline] [--json] [matcher options]\n"
    "  bad-1/2/4 (% of valid GT pixels, non-occluded with --mask, with error > N px or no estimate),\n"
    "  average |error| of the estimated pixels, density, median ms of single-thread (1t) and 2-thread\n"
    "  (2t) runs (1t: CPU time of the thread, steadier on a loaded machine, and wall time), for the Kestrel matcher and, in the same run, OpenCV StereoBM and StereoSGBM with\n"
    "  the same disparity range. GT formats: .pfm px; .tif float32 px (Cones); PNG/BMP integer / S\n"
    "  (Tsukuba x16 BMP: S=16, picked automatically for names with 'x16'; Aloe PNG: S=1).\n"
    "  --scale F down-samples images and GT (disparities x F).\n") + kestrel::stereo::cli::matcher_usage();

}  // namespace

KESTREL_REGISTER_COMMAND("eval disparity", "disparity accuracy/speed vs ground truth and OpenCV", kUsage.c_str(),
                         run_eval);
