// Disparity -> 3D points in camera_left_optical_frame (z forward, x right, y down), metres.
#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "kestrel/common/stereo_calibration.h"

namespace kestrel::stereo {

struct PointXYZ {
  float x, y, z;
};

struct PointCloudOptions {
  double max_range_m = 7.0;   ///< points with z (depth) beyond this are dropped (ray kept as free)
  double min_range_m = 0.05;  ///< closer points are dropped (and not used as free rays)
  double voxel_size_m = 0.0;  ///< > 0: one point (centroid) per voxel of this edge length
  int free_ray_stride = 8;    ///< sample every n-th pixel in x and y for free-space rays; 0 = none
  int pixel_stride = 1;       ///< use every n-th pixel in x and y for points
};

struct PointCloud {
  std::vector<PointXYZ> points;     ///< camera_left_optical_frame, m
  /// Unit direction (camera_left_optical_frame) of sampled pixels with no valid disparity or
  /// beyond max_range_m: nothing was seen closer than max_range along them, so a mapper can
  /// mark them free up to max_range_m.
  std::vector<PointXYZ> free_rays;
};

/// Triangulates (eq. 3.9): Z = fx * B / d, X = (u - cx) Z / fx, Y = (v - cy) Z / fy. `calib`
/// must be the rectified model of the images the disparity came from.
PointCloud disparity_to_cloud(const cv::Mat& disparity, const StereoCalibration& calib,
                              const PointCloudOptions& options = {});

/// Writes binary little-endian PLY with float x, y, z.
void write_ply(const std::string& path, const std::vector<PointXYZ>& points);

}  // namespace kestrel::stereo
