// Fuzz target: KITTI odometry reader (components/datasets/src/kitti.cpp).
// The first byte selects which file of a temp KITTI sequence the rest of the input is; the
// other files are valid (4 frames, 8x6 gray PNGs for image_0/ and image_1/):
//   bits 0-1 of byte 0 (3 counts as 0):
//     0: calib.txt  -> parse_kitti_calib, then KittiSource
//     1: times.txt  -> KittiSource (with a valid 4-row poses.txt) + next()
//     2: poses.txt  -> KittiSource ground truth (row count vs times.txt) + next()
//   bit 2 of byte 0: ErrorPolicy kStop instead of kSkip.
// Contract: bad input throws kestrel::InputError / std::invalid_argument only.
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "fuzz_common.h"
#include "kestrel/common/error.h"
#include "kestrel/datasets/kitti.h"

namespace {

constexpr int kFrames = 4;
// KITTI odometry sequence 00 projections (P0 left gray, P1 right gray: baseline 0.537 m).
const char* kCalib =
    "P0: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 0.000000000000e+00 0.000000000000e+00 "
    "7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 0.000000000000e+00\n"
    "P1: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.861448000000e+02 0.000000000000e+00 "
    "7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 0.000000000000e+00\n";
const char* kTimes = "0.000000e+00\n1.036224e-01\n2.072448e-01\n3.108673e-01\n";
const char* kPoses =
    "1 0 0 0 0 1 0 0 0 0 1 0\n"
    "1 0 0 0.01 0 1 0 0 0 0 1 0.8\n"
    "1 0 0 0.02 0 1 0 0 0 0 1 1.6\n"
    "1 0 0 0.03 0 1 0 0 0 0 1 2.4\n";

// The sequence folder with its images, made once per process.
const std::string& sequence_dir() {
  static const std::string dir = [] {
    namespace fs = std::filesystem;
    const std::string d = kestrel::fuzz::scratch_dir() + "/kitti/sequences/00";
    for (const char* side : {"image_0", "image_1"}) {
      fs::create_directories(d + "/" + side);
      for (int i = 0; i < kFrames; ++i) {
        const cv::Mat img(6, 8, CV_8UC1, cv::Scalar(40 * i + 10));
        const std::string name = d + "/" + side + "/00000" + std::to_string(i) + ".png";
        if (!cv::imwrite(name, img)) std::abort();  // harness failure, not a finding
      }
    }
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const int mode = (data[0] & 3) % 3;
  kestrel::datasets::KittiOptions options;
  options.on_error = (data[0] & 4) ? kestrel::datasets::ErrorPolicy::kStop : kestrel::datasets::ErrorPolicy::kSkip;
  const uint8_t* body = data + 1;
  const size_t body_size = size - 1;
  const std::string& dir = sequence_dir();
  const auto put = [&](const char* file, int file_mode, const char* valid) {
    if (mode == file_mode)
      kestrel::fuzz::write_file(dir + "/" + file, body, body_size);
    else
      kestrel::fuzz::write_file(dir + "/" + file, valid);
  };
  put("calib.txt", 0, kCalib);
  put("times.txt", 1, kTimes);
  put("poses.txt", 2, kPoses);
  try {
    if (mode == 0) (void)kestrel::datasets::parse_kitti_calib(dir + "/calib.txt");
    kestrel::datasets::KittiSource source(dir, options);
    (void)source.calibration();
    (void)source.ground_truth();
    (void)source.size_hint();
    for (int i = 0; i < 2 * kFrames; ++i) {
      if (!source.next()) break;
    }
    (void)source.stats();
    (void)source.error();
  } catch (const kestrel::InputError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
