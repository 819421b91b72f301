#include "kestrel/stereo_depth/point_cloud.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>
#include <unordered_map>

#include "kestrel/common/error.h"

namespace kestrel::stereo {

PointCloud disparity_to_cloud(const cv::Mat& disparity, const StereoCalibration& calib,
                              const PointCloudOptions& o) {
  if (disparity.type() != CV_32F) throw std::invalid_argument("disparity must be CV_32F");
  if (!(calib.fx > 0 && calib.fy > 0 && calib.baseline_m > 0))
    throw std::invalid_argument("calibration needs positive fx, fy and baseline");
  if (o.pixel_stride < 1 || o.free_ray_stride < 0 || !(o.max_range_m > o.min_range_m) || o.voxel_size_m < 0)
    throw std::invalid_argument("invalid PointCloudOptions");
  if (o.free_ray_window_px < 0 || o.search_max_disparity < 0 || !(o.free_ray_margin_px >= 0.0) || !(o.free_ray_margin_m >= 0.0))
    throw std::invalid_argument("invalid PointCloudOptions (free-ray window/margins must be >= 0)");
  PointCloud cloud;
  const double fb = calib.fx * calib.baseline_m;
  const double d_min = fb / o.max_range_m;  // smaller disparity = farther than max range
  auto valid = [](float d) { return std::isfinite(d) && d > 0.0f; };
  // Largest valid disparity (= nearest surface) in the window around (u, v); 0 if there is none.
  // Too-far matches count: they prove the space in front of them free as well.
  // Left of search_max_disparity close surfaces could not be matched at all, so the window reaches
  // right to where the full search range applies: a surface seen there bounds the ray as well.
  auto nearest_disparity = [&](int u, int v) {
    const int w = o.free_ray_window_px;
    const int x_end = std::min(disparity.cols - 1, std::max(u, o.search_max_disparity) + w);
    float best = 0.0f;
    for (int y = std::max(0, v - w); y <= std::min(disparity.rows - 1, v + w); ++y) {
      const float* row = disparity.ptr<float>(y);
      for (int x = std::max(0, u - w); x <= x_end; ++x)
        if (valid(row[x]) && row[x] > best) best = row[x];
    }
    return best;
  };
  // Free-space end point along the ray of pixel (u, v) at optical depth z (m).
  auto free_end = [&](int u, int v, double z) {
    cloud.free_rays.push_back({static_cast<float>((u - calib.cx) / calib.fx * z),
                               static_cast<float>((v - calib.cy) / calib.fy * z), static_cast<float>(z)});
  };
  // No depth: free to the nearest neighbouring surface (minus the margins), or to max range.
  auto no_return_ray = [&](int u, int v) {
    const double x = (u - calib.cx) / calib.fx, y = (v - calib.cy) / calib.fy;
    const double ray_norm = std::sqrt(x * x + y * y + 1.0);
    const float d_near = o.free_ray_window_px > 0 ? nearest_disparity(u, v) : 0.0f;
    if (d_near <= 0.0f) {
      free_end(u, v, o.max_range_m / ray_norm);  // Euclidean length exactly max_range_m
      return;
    }
    const double z = fb / (d_near + o.free_ray_margin_px) - o.free_ray_margin_m;
    if (z * ray_norm < o.min_range_m) return;  // too little free space to be worth a ray
    free_end(u, v, z);
  };
  for (int v = 0; v < disparity.rows; ++v) {
    const float* d = disparity.ptr<float>(v);
    const bool ray_row = o.free_ray_stride > 0 && v % o.free_ray_stride == 0;
    for (int u = 0; u < disparity.cols; ++u) {
      const bool ray_px = ray_row && u % o.free_ray_stride == 0;
      const float dv = d[u];
      if (!valid(dv)) {
        if (ray_px) no_return_ray(u, v);
        continue;
      }
      if (dv < d_min) {
        if (ray_px) free_end(u, v, fb / dv);  // measured beyond max range: free up to it
        continue;
      }
      if (v % o.pixel_stride != 0 || u % o.pixel_stride != 0) continue;
      const double z = fb / dv;
      if (z < o.min_range_m) continue;
      cloud.points.push_back({static_cast<float>((u - calib.cx) * z / calib.fx),
                              static_cast<float>((v - calib.cy) * z / calib.fy), static_cast<float>(z)});
    }
  }
  if (o.voxel_size_m > 0 && !cloud.points.empty()) {
    struct Acc {
      double x = 0, y = 0, z = 0;
      int n = 0;
      size_t order = 0;
    };
    std::unordered_map<uint64_t, Acc> voxels;
    const double inv = 1.0 / o.voxel_size_m;
    for (const auto& p : cloud.points) {
      const auto key = [&](double c) { return static_cast<uint64_t>(static_cast<int64_t>(std::floor(c * inv)) + (1 << 20)) & 0x1FFFFF; };
      const uint64_t k = (key(p.x) << 42) | (key(p.y) << 21) | key(p.z);
      auto [it, inserted] = voxels.try_emplace(k);
      if (inserted) it->second.order = voxels.size();
      it->second.x += p.x;
      it->second.y += p.y;
      it->second.z += p.z;
      ++it->second.n;
    }
    std::vector<std::pair<size_t, PointXYZ>> sorted;
    sorted.reserve(voxels.size());
    for (const auto& [k, a] : voxels)
      sorted.push_back({a.order, {static_cast<float>(a.x / a.n), static_cast<float>(a.y / a.n), static_cast<float>(a.z / a.n)}});
    std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    cloud.points.clear();
    for (const auto& s : sorted) cloud.points.push_back(s.second);
  }
  return cloud;
}

void write_ply(const std::string& path, const std::vector<PointXYZ>& points) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw InputError(path, "", "cannot write PLY file");
  out << "ply\nformat binary_little_endian 1.0\ncomment kestrel stereo cloud, camera_left_optical_frame, metres\n"
      << "element vertex " << points.size() << "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  out.write(reinterpret_cast<const char*>(points.data()), static_cast<std::streamsize>(points.size() * sizeof(PointXYZ)));
  if (!out) throw InputError(path, "", "write failed");
}

}  // namespace kestrel::stereo
