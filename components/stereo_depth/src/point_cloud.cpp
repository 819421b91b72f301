#include "kestrel/stereo_depth/point_cloud.h"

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
  PointCloud cloud;
  const double fb = calib.fx * calib.baseline_m;
  const double d_min = fb / o.max_range_m;  // smaller disparity = farther than max range
  auto ray = [&](int u, int v) {
    const double x = (u - calib.cx) / calib.fx, y = (v - calib.cy) / calib.fy;
    const double n = std::sqrt(x * x + y * y + 1.0);
    cloud.free_rays.push_back({static_cast<float>(x / n), static_cast<float>(y / n), static_cast<float>(1.0 / n)});
  };
  for (int v = 0; v < disparity.rows; ++v) {
    const float* d = disparity.ptr<float>(v);
    const bool ray_row = o.free_ray_stride > 0 && v % o.free_ray_stride == 0;
    for (int u = 0; u < disparity.cols; ++u) {
      const bool ray_px = ray_row && u % o.free_ray_stride == 0;
      const float dv = d[u];
      if (!std::isfinite(dv) || dv <= 0.0f || dv < d_min) {
        if (ray_px) ray(u, v);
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
