// Shared command-line handling of the stereo commands (internal to the CLI plugin).
#pragma once

#include <opencv2/core.hpp>

#include <functional>
#include <string>
#include <vector>

#include "kestrel/common/cli.h"
#include "kestrel/stereo_depth/disparity.h"

namespace kestrel::stereo::cli {

/// Flags (options without value) understood by read_matcher_options.
std::vector<std::string> matcher_flags();
/// Usage text of the matcher options.
const char* matcher_usage();
/// Reads --method --min-disp --max-disp --block --paths --cost --p1 --p2 --uniqueness --no-lr
/// --lr-diff --speckle --speckle-range --no-subpixel --no-prefilter --threads --scalar.
/// Throws kestrel::cli::UsageError for invalid values.
DisparityOptions read_matcher_options(const kestrel::cli::Args& args);

/// OpenCV StereoBM / StereoSGBM baselines with the same disparity range and the parameters
/// of OpenCV's own stereo_match sample (prefilter cap 31/63, uniqueness 15/10, speckle window
/// 100 and range 2 px, LR max diff 1, SGBM P1 = 8 w^2, P2 = 32 w^2). Output as Kestrel's: CV_32F
/// px, NaN invalid.
cv::Mat opencv_bm(const cv::Mat& left, const cv::Mat& right, const DisparityOptions& o, int block_size);
cv::Mat opencv_sgbm(const cv::Mat& left, const cv::Mat& right, const DisparityOptions& o, int block_size,
                    bool full_8_paths);

/// Median wall time and median CPU time of the calling thread, ms, over `runs` calls of fn
/// (after one warm-up call). On a shared, loaded machine the thread CPU time of
/// single-threaded work is the steadier figure; wall time is what a 2-thread run needs.
struct Timing {
  double wall_ms = 0, cpu_ms = 0;
};
template <typename Fn>
Timing median_ms(int runs, Fn fn);
double thread_cpu_ms();

double median_of(std::vector<double> v);

/// Single-thread (thread CPU and wall) and 2-thread (wall) medians of one matcher.
struct ThreadTimings {
  double ms_1t = 0, ms_1t_wall = 0, ms_2t = 0;
};
/// OpenCV matcher `fn`: cv::setNumThreads(1) then (2); leaves cv::setNumThreads(1) set.
ThreadTimings time_opencv(int runs, const std::function<cv::Mat()>& fn);
/// Kestrel matcher with options.threads = 1 and then 2.
ThreadTimings time_kestrel(int runs, const DisparityOptions& o, const cv::Mat& left, const cv::Mat& right);

}  // namespace kestrel::stereo::cli

#include <chrono>
namespace kestrel::stereo::cli {
template <typename Fn>
Timing median_ms(int runs, Fn fn) {
  fn();
  std::vector<double> t, c;
  for (int i = 0; i < runs; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_ms();
    fn();
    c.push_back(thread_cpu_ms() - c0);
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return {median_of(t), median_of(c)};
}
}  // namespace kestrel::stereo::cli
