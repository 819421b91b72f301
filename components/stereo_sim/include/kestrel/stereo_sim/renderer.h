// Ray-traced rectified stereo renderer (Embree 3 user geometry over the analytic
// primitives of a World; the hit primitive is re-intersected in double precision, so depth
// is exact up to double rounding).
//
// Frames: the pose given to render() is T_map_camera of the LEFT camera in its
// body-aligned frame (x forward, y left, z up). Images use the optical frame
// camera_left_optical_frame (z forward, x right, y down): pixel (u, v) (integer = pixel
// centre) looks along ((u - cx)/fx, (v - cy)/fy, 1). The right camera is the left one
// shifted by +baseline along optical x (= body -y), same intrinsics, row-aligned; so a
// point at depth Z seen at (u, v) in the left image is at (u - fx*B/Z, v) in the right one.
//
// Outputs: 8-bit mono left/right (optionally rgb8), depth of the left image as float32
// metres (z in the optical frame, +inf where the ray hits nothing/sky). Shading is
// lambert + ambient with a fixed sun, two-sided, no shadows. Optional seeded Gaussian
// pixel noise and exposure gain (off by default). Rendering is deterministic: the same
// world, options (including seed), pose and time give identical bytes for any thread
// count and trace mode.
//
// Threading: render() uses `threads` worker threads over row bands. One StereoRenderer
// must not be used by two threads at once (it updates the moving people per call);
// create one renderer per thread instead.
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "kestrel/common/stereo_calibration.h"
#include "kestrel/stereo_sim/world.h"

namespace kestrel::sim {

enum class TraceMode {
  kEmbreeStream,  ///< Embree rtcIntersect1M over coherent row chunks (default, fastest)
  kEmbreeSingle,  ///< Embree rtcIntersect1, one ray at a time
  kBruteForce     ///< naive baseline: every ray tested against every primitive, no BVH
};
const char* trace_mode_name(TraceMode mode);

struct RenderOptions {
  int threads = 0;                       ///< 0 = std::thread::hardware_concurrency()
  TraceMode mode = TraceMode::kEmbreeStream;
  bool render_right = true;              ///< false: left image + depth only
  bool rgb = false;                      ///< also produce rgb8 images
  double noise_sigma = 0.0;              ///< Gaussian pixel noise, grey levels (0 = off)
  uint64_t noise_seed = 0;               ///< seed of the pixel noise
  double gain = 1.0;                     ///< exposure gain applied before quantisation
  double max_range = 1000.0;             ///< m; beyond this a ray sees sky
  bool trilinear = false;                ///< trilinear texture filtering (slower, smoother)
};

struct StereoFrame {
  cv::Mat left;       ///< CV_8UC1
  cv::Mat right;      ///< CV_8UC1 (empty when render_right = false)
  cv::Mat left_rgb;   ///< CV_8UC3 (BGR order, OpenCV convention; empty unless rgb)
  cv::Mat right_rgb;  ///< CV_8UC3
  cv::Mat depth;      ///< CV_32FC1, metres, optical z of the left image, +inf = sky
  double t = 0.0;     ///< s
  Eigen::Isometry3d T_map_camera = Eigen::Isometry3d::Identity();
};

/// Rectified default of the simulator: 640x480, fx = fy = 420 px, principal point at the
/// image centre, baseline 0.23 m. `hfov_deg` > 0 derives fx = fy from a horizontal FOV.
StereoCalibration default_sim_calibration(int width = 640, int height = 480, double hfov_deg = 0.0);

/// Rotation taking optical-frame vectors into the body-aligned camera frame.
Eigen::Matrix3d R_body_optical();

class StereoRenderer {
 public:
  /// The world must outlive the renderer. Throws std::runtime_error if Embree fails.
  StereoRenderer(const World& world, const StereoCalibration& calib, RenderOptions options = {});
  ~StereoRenderer();
  StereoRenderer(const StereoRenderer&) = delete;
  StereoRenderer& operator=(const StereoRenderer&) = delete;

  /// Renders the stereo pair seen from T_map_camera (left camera, body-aligned) at time t.
  /// Throws kestrel::InputError for a non-finite pose or time.
  StereoFrame render(const Eigen::Isometry3d& T_map_camera, double t = 0.0);

  /// Projects a map point into both images. Returns false when it is behind the camera.
  /// uv_right = uv_left - (fx*B/Z, 0) by construction of the rectified model.
  bool project(const Eigen::Isometry3d& T_map_camera, const Eigen::Vector3d& p_map, Eigen::Vector2d* uv_left,
               Eigen::Vector2d* uv_right, double* depth) const;
  /// Map-frame origin and direction of the left pixel (u, v); the direction has optical
  /// z component 1, so the ray parameter of a hit equals its depth.
  void pixel_ray(const Eigen::Isometry3d& T_map_camera, double u, double v, Eigen::Vector3d* origin,
                 Eigen::Vector3d* dir) const;

  const StereoCalibration& calibration() const { return calib_; }
  const RenderOptions& options() const { return options_; }
  void set_options(const RenderOptions& options) { options_ = options; }
  /// Embree's widest native packet (1, 4, 8 or 16) on this CPU: which SIMD path ran.
  int embree_native_width() const;

 private:
  struct Impl;
  const World& world_;
  StereoCalibration calib_;
  RenderOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kestrel::sim
