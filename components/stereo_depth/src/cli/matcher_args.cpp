#include "matcher_args.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>

#include <time.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace kestrel::stereo::cli {

std::vector<std::string> matcher_flags() { return {"no-lr", "no-subpixel", "no-prefilter", "scalar"}; }

const char* matcher_usage() {
  return "matcher options:\n"
         "  --method bm-sad|bm-ssd|bm-ncc|sgm   (default sgm)\n"
         "  --min-disp N (default 0)  --max-disp N (default 64; max-min a multiple of 16)\n"
         "  --block N        BM window side, odd (default 9)\n"
         "  --paths 4|8      SGM paths (default 4)   --cost census|bt (default census)\n"
         "  --p1 N --p2 N    SGM penalties (default 8 / 90)\n"
         "  --uniqueness N   percent (default: 10 for BM, 0 for SGM; 0 = off)\n"
         "  --no-lr          disable the left-right check  --lr-diff N (default 3 px)\n"
         "  --speckle N      max speckle size (default 100; 0 = off)  --speckle-range R (default 2 px)\n"
         "  --no-subpixel    --no-prefilter (BM SAD/SSD on raw intensity)\n"
         "  --threads 1|2    --scalar (portable kernels, no SIMD)\n";
}

DisparityOptions read_matcher_options(const kestrel::cli::Args& args) {
  DisparityOptions o;
  try {
    o.method = parse_method(args.get("method", "sgm"));
    o.sgm_cost = parse_sgm_cost(args.get("cost", "census"));
  } catch (const std::invalid_argument& e) {
    throw kestrel::cli::UsageError(e.what());
  }
  o.min_disparity = static_cast<int>(args.get_int("min-disp", 0));
  o.max_disparity = static_cast<int>(args.get_int("max-disp", 64));
  o.block_size = static_cast<int>(args.get_int("block", o.block_size));
  o.sgm_paths = static_cast<int>(args.get_int("paths", o.sgm_paths));
  o.p1 = static_cast<int>(args.get_int("p1", o.p1));
  o.p2 = static_cast<int>(args.get_int("p2", o.p2));
  o.uniqueness_ratio = static_cast<int>(args.get_int("uniqueness", o.uniqueness_ratio));
  o.lr_check = !args.flag("no-lr");
  o.lr_max_diff = static_cast<int>(args.get_int("lr-diff", o.lr_max_diff));
  o.speckle_window = static_cast<int>(args.get_int("speckle", o.speckle_window));
  o.speckle_range = static_cast<float>(args.get_double("speckle-range", o.speckle_range));
  o.subpixel = !args.flag("no-subpixel");
  o.prefilter = !args.flag("no-prefilter");
  o.threads = static_cast<int>(args.get_int("threads", 1));
  o.force_scalar = args.flag("scalar");
  try {
    o.validate();
  } catch (const std::invalid_argument& e) {
    throw kestrel::cli::UsageError(e.what());
  }
  return o;
}

namespace {
cv::Mat from_fixed16(const cv::Mat& d16, int min_disparity) {
  cv::Mat out(d16.size(), CV_32F);
  for (int y = 0; y < d16.rows; ++y) {
    const int16_t* s = d16.ptr<int16_t>(y);
    float* d = out.ptr<float>(y);
    for (int x = 0; x < d16.cols; ++x)
      d[x] = s[x] < min_disparity * 16 ? std::numeric_limits<float>::quiet_NaN() : s[x] / 16.0f;
  }
  return out;
}
}  // namespace

cv::Mat opencv_bm(const cv::Mat& left, const cv::Mat& right, const DisparityOptions& o, int block_size) {
  auto bm = cv::StereoBM::create(o.max_disparity - o.min_disparity, block_size);
  bm->setMinDisparity(o.min_disparity);
  bm->setPreFilterCap(31);
  bm->setTextureThreshold(10);
  bm->setUniquenessRatio(15);
  bm->setSpeckleWindowSize(100);
  bm->setSpeckleRange(32);
  bm->setDisp12MaxDiff(1);
  cv::Mat d16;
  bm->compute(left, right, d16);
  return from_fixed16(d16, o.min_disparity);
}

cv::Mat opencv_sgbm(const cv::Mat& left, const cv::Mat& right, const DisparityOptions& o, int block_size,
                    bool full_8_paths) {
  const int w2 = block_size * block_size;
  auto sgbm = cv::StereoSGBM::create(o.min_disparity, o.max_disparity - o.min_disparity, block_size, 8 * w2, 32 * w2,
                                     1, 63, 10, 100, 32,
                                     full_8_paths ? cv::StereoSGBM::MODE_HH : cv::StereoSGBM::MODE_SGBM);
  cv::Mat d16;
  sgbm->compute(left, right, d16);
  return from_fixed16(d16, o.min_disparity);
}

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

ThreadTimings time_opencv(int runs, const std::function<cv::Mat()>& fn) {
  ThreadTimings t;
  cv::setNumThreads(1);
  const Timing one = median_ms(runs, fn);
  t.ms_1t = one.cpu_ms;
  t.ms_1t_wall = one.wall_ms;
  cv::setNumThreads(2);
  t.ms_2t = median_ms(runs, fn).wall_ms;
  cv::setNumThreads(1);
  return t;
}

ThreadTimings time_kestrel(int runs, const DisparityOptions& o, const cv::Mat& left, const cv::Mat& right) {
  DisparityOptions o1 = o, o2 = o;
  o1.threads = 1;
  o2.threads = 2;
  const DisparityMatcher m1(o1), m2(o2);
  ThreadTimings t;
  const Timing one = median_ms(runs, [&] { m1.compute(left, right); });
  t.ms_1t = one.cpu_ms;
  t.ms_1t_wall = one.wall_ms;
  t.ms_2t = median_ms(runs, [&] { m2.compute(left, right); }).wall_ms;
  return t;
}

double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace kestrel::stereo::cli
