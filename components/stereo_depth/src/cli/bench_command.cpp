// kestrel bench stereo: every Kestrel matcher vs OpenCV StereoBM / StereoSGBM, 640x480, 64 disparities.
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>

#include "kestrel/common/cli.h"
#include "kestrel/stereo_depth/disparity.h"
#include "kestrel/stereo_depth/image_io.h"
#include "matcher_args.h"

namespace {

namespace ks = kestrel::stereo;

struct Entry {
  std::string name, baseline, simd;
  ks::cli::ThreadTimings t;  // 1t: thread CPU time (and wall); 2t: wall time
};

// Smoothly varying random texture shifted by a known disparity field (fallback input).
void synthetic_pair(cv::Size s, cv::Mat* l, cv::Mat* r) {
  std::mt19937 rng(42);
  std::uniform_int_distribution<int> u(0, 255);
  cv::Mat tex(s.height, s.width + 80, CV_8U);
  for (int y = 0; y < tex.rows; ++y)
    for (int x = 0; x < tex.cols; ++x) tex.at<uint8_t>(y, x) = static_cast<uint8_t>(u(rng));
  cv::GaussianBlur(tex, tex, cv::Size(3, 3), 0.8);
  *l = cv::Mat(s, CV_8U);
  *r = cv::Mat(s, CV_8U);
  for (int y = 0; y < s.height; ++y)
    for (int x = 0; x < s.width; ++x) {
      const int d = 8 + (48 * y) / s.height;
      l->at<uint8_t>(y, x) = tex.at<uint8_t>(y, x + 64);
      r->at<uint8_t>(y, x) = tex.at<uint8_t>(y, x + 64 + d);
    }
}

int run_bench(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json", "synthetic"});
  const bool json = args.flag("json");
  const int runs = static_cast<int>(args.get_int("runs", 7));
  const std::string lp = args.get("left", "../shared/data/opencv-aloe/aloeL.jpg");
  const std::string rp = args.get("right", "../shared/data/opencv-aloe/aloeR.jpg");
  const bool synthetic = args.flag("synthetic");
  const std::string only = args.get("only", "");
  args.reject_unknown();
  if (runs < 5) throw kestrel::cli::UsageError("--runs must be >= 5");
  const cv::Size size(640, 480);
  cv::Mat left, right;
  std::string input;
  if (!synthetic && std::ifstream(lp).good() && std::ifstream(rp).good()) {
    cv::resize(ks::load_gray(lp), left, size, 0, 0, cv::INTER_AREA);
    cv::resize(ks::load_gray(rp), right, size, 0, 0, cv::INTER_AREA);
    input = lp + " resized to 640x480";
  } else {
    synthetic_pair(size, &left, &right);
    input = "synthetic random texture 640x480 (disparity 8..56)";
  }
  ks::DisparityOptions base;
  base.min_disparity = 0;
  base.max_disparity = 64;
  struct Config {
    std::string name, baseline;
    ks::DisparityOptions o;
  };
  std::vector<Config> configs;
  auto add = [&](const std::string& name, const std::string& bl, auto tweak) {
    ks::DisparityOptions o = base;
    tweak(o);
    configs.push_back({name, bl, o});
  };
  add("kestrel bm-sad", "opencv-stereobm", [](auto& o) { o.method = ks::MatchMethod::kBmSad; });
  add("kestrel bm-sad (scalar)", "opencv-stereobm", [](auto& o) {
    o.method = ks::MatchMethod::kBmSad;
    o.force_scalar = true;
  });
  add("kestrel bm-ssd", "opencv-stereobm", [](auto& o) { o.method = ks::MatchMethod::kBmSsd; });
  add("kestrel bm-ncc", "opencv-stereobm", [](auto& o) { o.method = ks::MatchMethod::kBmNcc; });
  for (int paths : {4, 8})
    for (auto cost : {ks::SgmCost::kCensus, ks::SgmCost::kBirchfieldTomasi}) {
      const std::string n = "kestrel sgm-" + std::to_string(paths) +
                            (cost == ks::SgmCost::kCensus ? "-census" : "-bt");
      const std::string bl = paths == 4 ? "opencv-stereosgbm" : "opencv-stereosgbm-hh";
      add(n, bl, [&](auto& o) {
        o.sgm_paths = paths;
        o.sgm_cost = cost;
      });
    }
  add("kestrel sgm-8-census (scalar)", "opencv-stereosgbm-hh", [](auto& o) { o.force_scalar = true; });
  // --only: a profiling aid; keeps the configurations whose name contains the text and the
  // baselines they are compared with.
  if (!only.empty()) {
    std::vector<Config> kept;
    for (const auto& c : configs)
      if (c.name.find(only) != std::string::npos) kept.push_back(c);
    if (kept.empty()) throw kestrel::cli::UsageError("--only '" + only + "' matches no configuration");
    configs = kept;
  }
  auto needed = [&](const std::string& baseline) {
    for (const auto& c : configs)
      if (c.baseline == baseline) return true;
    return false;
  };
  std::vector<Entry> entries;
  const int prev = cv::getNumThreads();
  cv::setNumThreads(1);
  for (const auto& c : configs) {
    Entry e{c.name, c.baseline, ks::DisparityMatcher(c.o).simd_path()};
    e.t = ks::cli::time_kestrel(runs, c.o, left, right);
    entries.push_back(e);
  }
  const int bm_block = base.block_size;
  for (int which = 0; which < 3; ++which) {
    Entry e{which == 0 ? "opencv-stereobm" : which == 1 ? "opencv-stereosgbm" : "opencv-stereosgbm-hh", "", "opencv"};
    if (!needed(e.name)) continue;
    e.t = ks::cli::time_opencv(runs, [&] {
      return which == 0 ? ks::cli::opencv_bm(left, right, base, bm_block)
                        : ks::cli::opencv_sgbm(left, right, base, 5, which == 2);
    });
    entries.push_back(e);
  }
  cv::setNumThreads(prev);
  auto find = [&](const std::string& n) -> const Entry* {
    for (const auto& e : entries)
      if (e.name == n) return &e;
    return nullptr;
  };
  if (json) {
    nlohmann::json j;
    j["input"] = input;
    j["width"] = 640;
    j["height"] = 480;
    j["disparities"] = 64;
    j["runs"] = runs;
    j["best_simd"] = ks::best_simd_path();
    j["results"] = nlohmann::json::array();
    for (const auto& e : entries) {
      nlohmann::json r = {{"name", e.name},
                           {"simd", e.simd},
                           {"ms_1t_cpu", e.t.ms_1t},
                           {"ms_1t_wall", e.t.ms_1t_wall},
                           {"ms_2t_wall", e.t.ms_2t}};
      if (const Entry* b = find(e.baseline)) {
        r["baseline"] = e.baseline;
        r["speedup_1t"] = b->t.ms_1t / e.t.ms_1t;
        r["speedup_2t"] = b->t.ms_2t / e.t.ms_2t;
      }
      j["results"].push_back(r);
    }
    std::cout << j.dump() << "\n";
  } else {
    std::printf("kestrel bench stereo: %s, 64 disparities, median of %d runs\n", input.c_str(), runs);
    std::printf("%-32s %-22s %10s %10s %10s  %-22s %8s %8s\n", "method", "simd", "1t cpu ms", "1t wall ms",
                "2t wall ms", "baseline", "x(1t)", "x(2t)");
    for (const auto& e : entries) {
      const Entry* b = find(e.baseline);
      std::printf("%-32s %-22s %10.2f %10.2f %10.2f  %-22s %8.2f %8.2f\n", e.name.c_str(), e.simd.c_str(), e.t.ms_1t,
                  e.t.ms_1t_wall, e.t.ms_2t, b ? e.baseline.c_str() : "-", b ? b->t.ms_1t / e.t.ms_1t : 0.0,
                  b ? b->t.ms_2t / e.t.ms_2t : 0.0);
    }
    std::printf("x = baseline time / Kestrel time (> 1: Kestrel faster); x(1t) uses thread CPU time.\n"
                "OpenCV 1t = cv::setNumThreads(1), 2t = cv::setNumThreads(2); Kestrel 2t = threads: 2.\n");
  }
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("bench stereo", "stereo matcher speed vs OpenCV StereoBM/StereoSGBM (640x480, 64 disp)",
                         "kestrel bench stereo [--left L --right R | --synthetic] [--runs N>=5] [--only TEXT] [--json]\n"
                         "  --only TEXT: run only the Kestrel configurations whose name contains TEXT (and their baselines).\n"
                         "  Default input: Aloe (../shared/data/opencv-aloe) resized to 640x480.\n",
                         run_bench);
