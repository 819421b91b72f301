// kestrel bench datasets: reader throughput against a plain cv::imread loop over the same files.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/datasets/dataset.h"

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Baseline: what a user would write by hand for an EuRoC folder, no checks and no pairing.
size_t baseline_pass(const std::string& mav0) {
  std::ifstream csv(mav0 + "/cam0/data.csv");
  size_t pairs = 0;
  for (std::string line; std::getline(csv, line);) {
    if (line.empty() || line[0] == '#') continue;
    const std::string file = line.substr(line.find(',') + 1);
    const cv::Mat l = cv::imread(mav0 + "/cam0/data/" + file, cv::IMREAD_GRAYSCALE);
    const cv::Mat r = cv::imread(mav0 + "/cam1/data/" + file, cv::IMREAD_GRAYSCALE);
    if (!l.empty() && !r.empty()) ++pairs;
  }
  return pairs;
}

int run_bench(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const bool as_json = args.flag("json");
  const std::string dir = args.get("dataset", "../shared/data/euroc-V1_01-micro");
  const long repeats = args.get_int("repeats", 5);
  args.reject_unknown();
  if (repeats < 1) throw kestrel::cli::UsageError("--repeats must be >= 1");
  if (kestrel::datasets::detect_format(dir) != "euroc")
    throw kestrel::cli::UsageError("bench datasets needs an EuRoC folder (the baseline reads EuRoC CSVs)");
  const std::string mav0 = dir + "/mav0";
  std::vector<double> reader_rate, baseline_rate;
  size_t reader_pairs = 0, baseline_pairs = 0;
  // Alternate which side runs first so cache warm-up and load drift hit both equally.
  for (long i = 0; i < repeats; ++i) {
    for (int side = 0; side < 2; ++side) {
      const bool reader = (side == 0) == (i % 2 == 0);
      const auto t0 = std::chrono::steady_clock::now();
      size_t pairs = 0;
      if (reader) {
        auto source = kestrel::datasets::open_stereo_source(dir);
        while (source->next()) ++pairs;
        reader_pairs = pairs;
      } else {
        pairs = baseline_pairs = baseline_pass(mav0);
      }
      const double rate = pairs / std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      (reader ? reader_rate : baseline_rate).push_back(rate);
    }
  }
  const double r = median(reader_rate), b = median(baseline_rate);
  nlohmann::json j = {{"dataset", dir},
                      {"repeats", repeats},
                      {"pairs", reader_pairs},
                      {"baseline", "cv::imread loop over cam0/data.csv (no pairing, no checks)"},
                      {"reader_pairs_per_s_median", r},
                      {"baseline_pairs_per_s_median", b},
                      {"ratio_reader_over_baseline", b > 0 ? r / b : 0.0},
                      {"simd", "none (PNG decoding is libpng via OpenCV imdecode)"}};
  if (as_json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("dataset %s, %zu pairs (baseline %zu), %ld repeats\n", dir.c_str(), reader_pairs, baseline_pairs,
                repeats);
    std::printf("  kestrel EurocSource   %8.1f pairs/s (median)\n", r);
    std::printf("  baseline cv::imread   %8.1f pairs/s (median)\n", b);
    std::printf("  ratio                 %8.3f\n", b > 0 ? r / b : 0.0);
  }
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("bench datasets", "EuRoC reader throughput vs a plain cv::imread loop",
                         "kestrel bench datasets [--dataset DIR] [--repeats 5] [--json]\n"
                         "  DIR defaults to ../shared/data/euroc-V1_01-micro (run from the repository root);\n"
                         "  prints median pairs/s of EurocSource (open + index + decode + checks) and of the\n"
                         "  baseline, and their ratio",
                         run_bench);
