// Test helpers: temporary folders and partial copies of the real EuRoC excerpt.
#pragma once

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "kestrel/common/stereo_calibration.h"

namespace kestrel::datasets::testing {

namespace fs = std::filesystem;

inline const std::string kEurocDir = "../shared/data/euroc-V1_01-micro";

#define KESTREL_REQUIRE_EUROC()                                                                  \
  do {                                                                                          \
    if (!std::filesystem::exists(::kestrel::datasets::testing::kEurocDir + "/mav0/cam0/data.csv")) \
      GTEST_SKIP() << "real EuRoC excerpt not found at " << ::kestrel::datasets::testing::kEurocDir; \
  } while (0)

class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "kestrel_datasets_XXXXXX").string();
    if (!mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& rel) const { return path_ + "/" + rel; }

 private:
  std::string path_;
};

inline void write_file(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

inline std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

inline std::vector<std::string> read_lines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

/// An ideal rectified rig: principal point at the image centre.
inline StereoCalibration rectified_calibration(int width, int height, double f, double baseline_m) {
  StereoCalibration c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = f;
  c.cx = width / 2.0;
  c.cy = height / 2.0;
  c.baseline_m = baseline_m;
  c.rectified = true;
  c.fill_rectified_projections();
  return c;
}

/// Copies the first `frames` rows of both cameras of the real excerpt (CSV rows, images,
/// sensor.yaml) into `dst` (a writable copy; the original stays untouched).
inline void copy_euroc_subset(const std::string& dst, size_t frames) {
  for (const char* cam : {"cam0", "cam1"}) {
    const fs::path src_cam = fs::path(kEurocDir) / "mav0" / cam;
    const fs::path dst_cam = fs::path(dst) / "mav0" / cam;
    fs::create_directories(dst_cam / "data");
    fs::copy_file(src_cam / "sensor.yaml", dst_cam / "sensor.yaml");
    fs::permissions(dst_cam / "sensor.yaml", fs::perms::owner_write, fs::perm_options::add);
    const auto lines = read_lines((src_cam / "data.csv").string());
    std::ofstream csv(dst_cam / "data.csv");
    size_t copied = 0;
    for (const auto& line : lines) {
      if (line.empty() || line[0] == '#') {
        csv << line << "\n";
        continue;
      }
      if (copied++ == frames) break;
      csv << line << "\n";
      const std::string file = line.substr(line.find(',') + 1);
      fs::copy_file(src_cam / "data" / file, dst_cam / "data" / file);
      fs::permissions(dst_cam / "data" / file, fs::perms::owner_write, fs::perm_options::add);
    }
  }
}

/// Image file of row `index` (0-based, data rows only) of a camera's data.csv in `dir`.
inline std::string euroc_image(const std::string& dir, const char* cam, size_t index) {
  const auto lines = read_lines(dir + "/mav0/" + cam + "/data.csv");
  size_t k = 0;
  for (const auto& line : lines) {
    if (line.empty() || line[0] == '#') continue;
    if (k++ == index) return dir + "/mav0/" + cam + "/data/" + line.substr(line.find(',') + 1);
  }
  return "";
}

}  // namespace kestrel::datasets::testing
