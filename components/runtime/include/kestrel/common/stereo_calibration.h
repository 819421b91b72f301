// Stereo calibration shared by the simulator, dataset players, the stereo depth
// component and visual odometry.
//
// Geometry after rectification (what every downstream algorithm uses): both images
// share the pinhole (fx, fy, cx, cy) in pixels and are row-aligned; the right camera
// sits `baseline_m` metres along +x of the left camera's optical frame
// (camera_left_optical_frame: z forward, x right, y down, REP-103). A point at depth Z
// seen at column u_left appears at u_right = u_left - fx * baseline / Z.
//
// Optionally the raw (unrectified) model is kept: per-camera K and distortion (plumb_bob
// = radtan k1,k2,p1,p2[,k3]), the rotation R and translation T (metres) taking points
// from the left camera frame to the right camera frame, and the rectification R1/R2/P1/P2
// from stereoRectify. These mirror ROS sensor_msgs/CameraInfo (K, D, R, P) so the YAML
// can be turned into two CameraInfo messages.
//
// YAML file layout (see docs/config.md):
//   width: 640  height: 480  fx: ..  fy: ..  cx: ..  cy: ..  baseline: 0.23
//   rectified: true|false
//   left:  {K: [9], D: [..], R: [9], P: [12], distortion_model: plumb_bob}   (optional)
//   right: {K: [9], D: [..], R: [9], P: [12], distortion_model: plumb_bob}   (optional)
//   R_left_to_right: [9]   T_left_to_right: [3]                              (optional)
#pragma once

#include <array>
#include <string>
#include <vector>

namespace kestrel {

struct CameraModel {
  std::array<double, 9> K{1, 0, 0, 0, 1, 0, 0, 0, 1};   ///< Raw intrinsics, row-major.
  std::vector<double> D;                                ///< Distortion coefficients.
  std::string distortion_model = "plumb_bob";
  std::array<double, 9> R{1, 0, 0, 0, 1, 0, 0, 0, 1};   ///< Rectifying rotation.
  std::array<double, 12> P{};                           ///< Rectified projection, row-major.
};

struct StereoCalibration {
  int width = 640;
  int height = 480;
  double fx = 500.0;  ///< px, rectified
  double fy = 500.0;  ///< px, rectified
  double cx = 319.5;  ///< px
  double cy = 239.5;  ///< px
  double baseline_m = 0.23;
  /// True when images arrive already rectified (simulator); false = apply left/right maps.
  bool rectified = true;
  bool has_raw = false;  ///< left/right/R/T below are meaningful.
  CameraModel left;
  CameraModel right;
  std::array<double, 9> R_left_to_right{1, 0, 0, 0, 1, 0, 0, 0, 1};
  std::array<double, 3> T_left_to_right{0, 0, 0};  ///< metres

  /// Disparity (px) of a point at depth z (m) and back.
  double disparity_at_depth(double z) const { return fx * baseline_m / z; }
  double depth_at_disparity(double d) const { return fx * baseline_m / d; }

  /// Fills P matrices of the rectified model from fx.. and baseline (ROS convention:
  /// right P has Tx = -fx * baseline).
  void fill_rectified_projections();

  /// Throws InputError naming `source` and the field for missing keys, wrong matrix
  /// sizes, NaN/inf or non-positive focal length/baseline/size.
  static StereoCalibration load(const std::string& path);
  static StereoCalibration parse(const std::string& yaml_text, const std::string& source);
  void save(const std::string& path) const;
  std::string to_yaml() const;
};

}  // namespace kestrel
