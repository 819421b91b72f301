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
  /// Half-size (px) of the square image window searched for valid depth around a pixel without a
  /// disparity. An invalid pixel says nothing about what lies behind it; its neighbours' nearest
  /// valid depth is a lower bound for the surface it sees (locally continuous surfaces), so its free
  /// ray stops in front of that depth. Only when the whole window is invalid (textureless wall, sky)
  /// is the ray free out to max_range_m. 0 = every invalid pixel is free to max_range_m.
  int free_ray_window_px = 8;
  /// The limited ray stops at the depth of disparity (d_nearest + margin_px), minus margin_m, so the
  /// stereo noise of the neighbours' surface (sigma_z = z^2 sigma_d / (f B)) is not carved.
  double free_ray_margin_px = 1.0;
  double free_ray_margin_m = 0.1;
  /// Exclusive upper bound (px) of the disparities the matcher searched; 0 = unknown (StereoDepth
  /// fills in DisparityOptions::max_disparity). Left of this column the search was cut by the image
  /// border (a disparity d needs column u - d >= 0), so surfaces closer than f B / u were invisible
  /// there and an invalid pixel at u < search_max_disparity says nothing about them. Its window
  /// therefore reaches right to column search_max_disparity + free_ray_window_px, where the full
  /// search range applies: a surface matched there bounds its ray. Only when that wider window is
  /// invalid too is the ray free to max_range_m (the same textureless-region assumption as above).
  int search_max_disparity = 0;
};

struct PointCloud {
  std::vector<PointXYZ> points;     ///< camera_left_optical_frame, m
  /// Free-space segments of sampled pixels without a usable depth, as the END POINT of the known
  /// free space along the pixel ray (camera_left_optical_frame, m; the segment starts at the camera
  /// centre and the end point itself is not free). Its norm is the free length:
  ///  * pixels beyond max_range_m: the measured (far) point, norm > max_range_m;
  ///  * invalid pixels with no valid depth in their window: norm == max_range_m (nothing was seen
  ///    closer than the stereo range);
  ///  * invalid pixels with valid neighbours: in front of the neighbours' nearest depth (see
  ///    free_ray_window_px), norm < max_range_m; omitted when that leaves less than min_range_m.
  /// A mapper treats ends at or beyond its max range as "free up to max range".
  std::vector<PointXYZ> free_rays;
};

/// Triangulates (eq. 3.9): Z = fx * B / d, X = (u - cx) Z / fx, Y = (v - cy) Z / fy. `calib`
/// must be the rectified model of the images the disparity came from.
PointCloud disparity_to_cloud(const cv::Mat& disparity, const StereoCalibration& calib,
                              const PointCloudOptions& options = {});

/// Writes binary little-endian PLY with float x, y, z.
void write_ply(const std::string& path, const std::vector<PointXYZ>& points);

}  // namespace kestrel::stereo
