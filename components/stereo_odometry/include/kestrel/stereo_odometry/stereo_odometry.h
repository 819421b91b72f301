// Stereo visual odometry (libviso2-style): features in the four images of two consecutive
// rectified stereo pairs, circular matching (L_{t-1} -> L_t -> R_t -> R_{t-1} -> L_{t-1}),
// triangulation at t-1, RANSAC + Gauss-Newton on the stereo reprojection error
// (motion_estimator.h), a constant-acceleration Kalman filter on the velocity that also
// provides the motion prior, tracking-loss detection with reset, and keyframe selection.
//
// Frames (REP-103/105):
//  - camera = rectified left camera optical frame (z forward, x right, y down);
//  - base   = base_link (x forward, y left, z up);
//  - odom   = the base pose at the first frame (T_odom_base(t0) = initial_pose).
//  T_base_camera is configurable; the default puts the camera at the base origin with the
//  optical axes mapped to body axes (z_opt = x_base, x_opt = -y_base, y_opt = -z_base).
//
// Usage (the DDS adapter calls only this):
//   StereoOdometry vo(calib, options);
//   OdometryResult r = vo.process(t, left_rect, right_rect);
//   publish r.T_odom_base, r.twist, r.pose_covariance, r.twist_covariance; on
//   r.is_keyframe hand vo.last_keyframe() to SLAM.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/common/stereo_calibration.h"
#include "kestrel/features/features.h"
#include "kestrel/features/matching.h"
#include "kestrel/stereo_odometry/kalman.h"
#include "kestrel/stereo_odometry/motion_estimator.h"

namespace kestrel::stereo_odometry {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

/// Default T_base_camera: optical axes mapped to body axes, zero translation.
Eigen::Isometry3d default_T_base_camera();

struct StereoOdometryOptions {
  features::FeatureOptions features = default_features();
  features::StereoMatchOptions stereo;   ///< ratio 0.6 / mutual; |dy| <= 1.5 px
  features::MatchOptions temporal;       ///< ratio 0.6 / mutual for L_{t-1} -> L_t
  double search_radius_px = 80;          ///< window around the motion-prior prediction
  double circle_radius_px = 6;           ///< R_t -> R_{t-1} must land on the partner within this
  /// The pixel sizes below are given for a camera with this focal length (px) and are scaled
  /// by fx / reference_focal_px, so they mean the same angle at any resolution:
  /// search_radius_px, circle_radius_px (>= 1.5 px), features.bucketing.cell_size_px (>= 8,
  /// same number of cells) and estimator.inlier_threshold_px (>= 0.5 px). The inlier
  /// threshold matters most: at 320x240 (fx 210) a 2 px gate admitted matches 4 px-at-640
  /// wrong and the VO drifted 5x more (docs/odometry.md). stereo.max_dy is a rectification
  /// tolerance and is not scaled. 0 uses every value as given.
  double reference_focal_px = 420;
  /// Adaptive SURF threshold: after each frame the Hessian threshold is multiplied by
  /// (detections per image / target_detections), limited to x0.5..x2 per frame and to
  /// [features.surf.hessian_threshold * min_threshold_fraction, features.surf.hessian_threshold],
  /// so a low-resolution or low-texture image still gives tracking enough candidates, while an
  /// image that already gives the target keeps the configured threshold. 0 = off.
  /// The keypoints, descriptors and points handed to SLAM (last_keyframe()) always come from
  /// the configured threshold: the features of the adapted threshold whose response clears it,
  /// stereo-matched among themselves, i.e. exactly what a fixed-threshold VO produces, so a
  /// keyframe's signature does not depend on the frames before it (a threshold-dependent
  /// signature broke relocalisation against a saved map, slam_integration_test).
  int target_detections = 800;
  double min_threshold_fraction = 1.0 / 16;
  /// Keyframe-referenced tracking (docs/odometry.md "Reference frame"): each frame is matched
  /// against the reference frame R and against the previous frame P. The pose is
  /// T_odom_R * T_R_cur, so while the vehicle hovers no frame-to-frame noise is integrated, as
  /// long as that measurement has at least max(min_inliers, reference_min_inlier_fraction x
  /// the inliers of the first frame after R) inliers and agrees with T_odom_P * T_P_cur: the
  /// squared Mahalanobis distance of the two poses under their summed covariances is at most
  /// reference_gate_chi2 (6 DOF; 22.5 = 99.9 %). Otherwise R is exhausted: the pose is
  /// T_odom_P * T_P_cur and the current frame becomes the reference. It also becomes the
  /// reference after more than reference_max_translation_m or reference_max_rotation_rad of
  /// motion since R. false: frame-to-frame (R is always the previous frame).
  bool reference_tracking = true;
  double reference_min_inlier_fraction = 0.5;
  /// Measured on experiment1 (docs/odometry.md): 0.3 m gave the least drift at 320x240 at
  /// 10 and 20 Hz (1 m: more wide-baseline matches lost, 0.1 m: frame-to-frame in flight).
  double reference_max_translation_m = 0.3;
  double reference_max_rotation_rad = 0.35;  ///< ~20 deg
  double reference_gate_chi2 = 22.5;
  double circle_ratio = 0.9;             ///< ratio test of the circular R_t -> R_{t-1} match
  double min_depth_m = 0.2, max_depth_m = 40;  ///< triangulated points outside are dropped
  MotionEstimatorOptions estimator;
  KalmanOptions kalman;
  int min_inliers = 15;                  ///< fewer -> status lost
  /// Recovery after a loss: the first frames after lost ones are matched against the last frame
  /// that tracked (besides the lost frame), as long as it is at most this old (s). The motion
  /// over the loss is then measured instead of dropped: the thesis' reset holds the pose across
  /// the lost frames, and a loss at the onset of a 1 rad/s turn left the heading 8.9 deg off for
  /// the rest of a real-time loop_course flight. Every frame within the gap tries it (one more
  /// match while tracking is lost), and the Kalman filter, whose velocity is its prior, is kept
  /// meanwhile (otherwise reset after 3 losses). 0 = off (reset only, as in the thesis).
  double recovery_max_gap_s = 0.5;
  double max_speed_mps = 15;             ///< a larger implied speed is treated as a failure
  // Keyframes: a new keyframe when any threshold is exceeded since the last one.
  double keyframe_translation_m = 0.25;
  double keyframe_rotation_rad = 0.26;   ///< ~15 deg
  /// Minimum fraction of the keyframe's tracks (as confirmed by the frame after it) that are
  /// still inliers.
  double keyframe_min_overlap = 0.5;
  Eigen::Isometry3d T_base_camera = default_T_base_camera();
  Eigen::Isometry3d initial_pose = Eigen::Isometry3d::Identity();  ///< T_odom_base at t0

  static features::FeatureOptions default_features();
  /// Throws std::invalid_argument naming the first invalid field.
  void validate() const;
};

enum class TrackingStatus { kOk, kReset, kLost };
const char* to_string(TrackingStatus s);

struct OdometryTimings {
  double detect_ms = 0, describe_ms = 0, match_ms = 0, estimate_ms = 0, total_ms = 0;
};

struct OdometryResult {
  double t = 0;  ///< seconds
  /// Pose of base_link in odom. On kLost it stays at the last good pose.
  Eigen::Isometry3d T_odom_base = Eigen::Isometry3d::Identity();
  /// Filtered body velocity in base_link: (vx, vy, vz) m/s, (wx, wy, wz) rad/s.
  Vector6d twist = Vector6d::Zero();
  /// REP-103 order (x, y, z, rotX, rotY, rotZ). pose_covariance: accumulated, expressed in
  /// odom (as nav_msgs/Odometry pose); twist_covariance: base_link; delta_covariance: the
  /// motion measurement of this frame (right perturbation in the current base frame) from the
  /// Gauss-Newton normal matrix: of the motion since the frame it was matched against (the
  /// reference or the previous frame), so a sum over frames is conservative under
  /// reference_tracking. pose_covariance propagates the reference's covariance instead and does
  /// not grow while the reference is kept.
  Matrix6d pose_covariance = Matrix6d::Zero();
  Matrix6d twist_covariance = Matrix6d::Identity();
  Matrix6d delta_covariance = Matrix6d::Zero();
  /// Motion since the previous processed frame: pose of the current base in the previous base
  /// (also under reference_tracking; the Kalman filter is fed with it).
  Eigen::Isometry3d T_prev_cur = Eigen::Isometry3d::Identity();
  TrackingStatus status = TrackingStatus::kOk;
  std::string status_reason;   ///< why lost/reset (empty when ok)
  bool is_keyframe = false;
  /// The prior-guided matching failed and the frame was matched again from zero motion with
  /// a doubled window (abrupt motion change); the result is from that second attempt.
  bool retried = false;
  /// The frame(s) before this one were lost and this motion was measured against the last frame
  /// that tracked (recovery_max_gap_s): the pose continues without a gap (status kOk).
  bool recovered = false;
  /// The motion was measured against the reference frame (reference_tracking); false: against
  /// the previous frame (the first frame after a reference switch, a fallback, frame-to-frame)
  /// or, when `recovered`, against the last tracked frame.
  bool against_reference = false;
  /// Frames from the frame the motion was measured against to this one (1 = the previous one).
  int reference_age = 0;
  /// Squared Mahalanobis distance between the reference and the previous-frame measurement of
  /// this pose (0 when only one was made).
  double reference_chi2 = 0;
  int features_left = 0, features_right = 0, stereo_matches = 0, temporal_matches = 0;
  int inliers = 0;
  double rms_px = 0;
  int detected_left = 0;          ///< detector output before bucketing / max_features
  double detector_threshold = 0;  ///< SURF Hessian threshold used for this frame (0: not SURF)
  OdometryTimings timings;
};

/// What SLAM needs from a keyframe: left-image features with descriptors and their 3D
/// points in the keyframe's camera frame, plus the pose. The features are those of the
/// configured SURF threshold even when tracking adapts it (see target_detections).
struct Keyframe {
  int64_t id = -1;
  double t = 0;
  Eigen::Isometry3d T_odom_base = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_base_camera = Eigen::Isometry3d::Identity();
  std::vector<cv::KeyPoint> keypoints;      ///< left image, pixels
  cv::Mat descriptors;                      ///< one row per keypoint (see FeatureSet::binary)
  bool binary = false;
  std::vector<Eigen::Vector3d> points_camera;  ///< metres, camera optical frame
  std::vector<int64_t> track_ids;           ///< stable ids of the features across frames
};

class StereoOdometry {
 public:
  /// `calibration` must describe the rectified pair (fx, fy, cx, cy, baseline).
  StereoOdometry(const StereoCalibration& calibration, StereoOdometryOptions options = {});
  ~StereoOdometry();

  /// Processes one rectified stereo pair (CV_8UC1 or CV_8UC3, equal sizes matching the
  /// calibration). Throws kestrel::InputError for empty/mismatched images, NaN or
  /// non-increasing time.
  OdometryResult process(double t, const cv::Mat& left_rectified, const cv::Mat& right_rectified);

  /// The most recent keyframe (valid after the first process()).
  const Keyframe& last_keyframe() const { return keyframe_; }
  const StereoOdometryOptions& options() const { return options_; }
  const StereoCamera& camera() const { return camera_; }
  /// Forgets the reference frame and the filter; the pose is kept.
  void reset();

 private:
  struct Frame;
  struct StereoPoints;
  /// Moves the SURF threshold towards options_.target_detections (see there).
  void adapt_threshold(double detections_per_image);
  /// Stereo matching within the disparity range of [min_depth_m, max_depth_m] and triangulation.
  StereoPoints triangulate(const features::FeatureSet& left, const features::FeatureSet& right) const;
  /// Temporal matching of `frame` against `source` in a window of `radius` px around the
  /// projection through `prior` (camera motion T_cur_source), the circular check, and RANSAC +
  /// LM. Adds to timings' match/estimate; returns the number of circular matches.
  size_t track(const Frame& frame, const Frame& source, const Eigen::Isometry3d& prior, double radius,
               std::vector<std::pair<int, int>>* pairs, MotionEstimate* est, OdometryTimings* timings);
  /// track() around `prior`; when that gives fewer than min_inliers, once more around
  /// `no_motion` (the source-relative pose of the previous frame) with a doubled window.
  size_t track_with_retry(const Frame& frame, const Frame& source, const Eigen::Isometry3d& prior,
                          const Eigen::Isometry3d& no_motion, double radius, std::vector<std::pair<int, int>>* pairs,
                          MotionEstimate* est, OdometryResult* r);
  /// Inliers a frame matched against reference_ needs for its result to be used.
  int reference_min_inliers() const;
  /// Fills keyframe_ from this frame's features at the configured SURF threshold.
  void store_keyframe(const Frame& frame, const features::FeatureSet& left, const features::FeatureSet& right,
                      const std::vector<int>& frame_rows_in_left, double threshold_used);
  StereoCamera camera_;
  StereoCalibration calibration_;
  StereoOdometryOptions options_;
  features::FeatureExtractor extractor_;
  MotionEstimator estimator_;
  ConstantAccelerationKalman kalman_;
  std::shared_ptr<const Frame> previous_;
  std::shared_ptr<const Frame> reference_;  // == previous_ right after a switch
  std::shared_ptr<const Frame> last_tracked_;  // newest frame whose motion was measured (or the first)
  int reference_first_inliers_ = -1;         // inliers of the first frame matched against reference_
  Keyframe keyframe_;
  Eigen::Isometry3d T_odom_base_;
  Matrix6d pose_cov_body_ = Matrix6d::Zero();
  double last_t_ = 0;
  bool have_time_ = false;
  bool lost_ = false;
  int64_t next_track_id_ = 0;
  int64_t next_keyframe_id_ = 0;
  int consecutive_lost_ = 0;
  int keyframe_reference_tracks_ = -1;  // keyframe tracks confirmed by the next frame
  double base_threshold_ = 0;  // configured SURF threshold, upper limit of the adaptation
};

}  // namespace kestrel::stereo_odometry
