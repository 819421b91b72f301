// StereoOdometry: circular matching against a reference frame, RANSAC/GN motion, Kalman prior,
// loss/reset, keyframes.
#include "kestrel/stereo_odometry/stereo_odometry.h"

#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cmath>
#include <stdexcept>
#include <unordered_set>
#include <algorithm>

#include "kestrel/common/error.h"

namespace kestrel::stereo_odometry {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// Adjoint of T in the (rho, phi) ordering: Exp(Ad_T e) = T Exp(e) T^-1.
Matrix6d adjoint(const Eigen::Isometry3d& T) {
  Matrix6d A = Matrix6d::Zero();
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d t = T.translation();
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  A.topLeftCorner<3, 3>() = R;
  A.topRightCorner<3, 3>() = tx * R;
  A.bottomRightCorner<3, 3>() = R;
  return A;
}

Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

/// T with its rotation projected back onto SO(3). Isometry3d::inverse() transposes the rotation,
/// so composing a pose with the inverse of another (the previous frame in the reference) turns
/// rounding into a non-orthonormal prior that the estimator keeps and the next composition
/// amplifies (x3 per frame in the 320x240 mission until SLAM refused the keyframe at 1e-3).
Eigen::Isometry3d orthonormalized(const Eigen::Isometry3d& T) {
  Eigen::Isometry3d out = T;
  out.linear() = Eigen::Quaterniond(T.linear()).normalized().toRotationMatrix();
  return out;
}

Eigen::Isometry3d exp_twist(const Vector6d& v, double dt) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d w = v.tail<3>() * dt;
  const double a = w.norm();
  if (a > 1e-12) T.linear() = Eigen::AngleAxisd(a, w / a).toRotationMatrix();
  T.translation() = v.head<3>() * dt;
  return T;
}

features::FeatureSet select_rows(const features::FeatureSet& s, const std::vector<int>& rows) {
  features::FeatureSet out;
  out.binary = s.binary;
  out.descriptors.create(int(rows.size()), s.descriptors.cols, s.descriptors.type());
  out.keypoints.reserve(rows.size());
  for (size_t k = 0; k < rows.size(); ++k) {
    out.keypoints.push_back(s.keypoints[rows[k]]);
    s.descriptors.row(rows[k]).copyTo(out.descriptors.row(int(k)));
  }
  return out;
}

cv::Mat to_gray(const cv::Mat& img, const char* which) {
  if (img.empty()) throw InputError(which, "pixels", "empty image");
  if (img.type() == CV_8UC1) return img;
  if (img.type() == CV_8UC3) {
    cv::Mat g;
    cv::cvtColor(img, g, cv::COLOR_BGR2GRAY);
    return g;
  }
  throw InputError(which, "type", "expected an 8-bit gray or BGR image");
}

}  // namespace

Eigen::Isometry3d default_T_base_camera() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // Columns: optical x (right) = -y_base, optical y (down) = -z_base, optical z (fwd) = x_base.
  T.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return T;
}

features::FeatureOptions StereoOdometryOptions::default_features() {
  features::FeatureOptions f;
  f.method = "usurf";  // frame-to-frame motion barely rotates the image: upright SURF is enough
  f.max_features = 800;
  f.bucketing = {40, 6};
  return f;
}

void StereoOdometryOptions::validate() const {
  auto need = [](bool ok, const char* field) {
    if (!ok) throw std::invalid_argument(std::string("StereoOdometryOptions.") + field + " is invalid");
  };
  need(search_radius_px > 0, "search_radius_px");
  need(circle_radius_px > 0, "circle_radius_px");
  need(circle_ratio > 0 && circle_ratio <= 1, "circle_ratio");
  need(min_depth_m > 0 && max_depth_m > min_depth_m, "min_depth_m/max_depth_m");
  need(min_inliers >= 3, "min_inliers");
  need(max_speed_mps > 0, "max_speed_mps");
  need(keyframe_translation_m > 0, "keyframe_translation_m");
  need(keyframe_rotation_rad > 0, "keyframe_rotation_rad");
  need(keyframe_min_overlap >= 0 && keyframe_min_overlap <= 1, "keyframe_min_overlap");
  need(reference_focal_px >= 0, "reference_focal_px");
  need(target_detections >= 0, "target_detections");
  need(min_threshold_fraction > 0 && min_threshold_fraction <= 1, "min_threshold_fraction");
  need(reference_min_inlier_fraction >= 0 && reference_min_inlier_fraction <= 1, "reference_min_inlier_fraction");
  need(reference_max_translation_m > 0, "reference_max_translation_m");
  need(reference_max_rotation_rad > 0, "reference_max_rotation_rad");
  need(recovery_max_gap_s >= 0, "recovery_max_gap_s");
  need(reference_gate_chi2 > 0, "reference_gate_chi2");
  need(T_base_camera.matrix().allFinite() && initial_pose.matrix().allFinite(), "T_base_camera/initial_pose");
}

const char* to_string(TrackingStatus s) {
  switch (s) {
    case TrackingStatus::kOk: return "ok";
    case TrackingStatus::kReset: return "reset";
    case TrackingStatus::kLost: return "lost";
  }
  return "?";
}

struct StereoOdometry::StereoPoints {
  features::FeatureSet left, right;  // stereo-matched features, row k of both = one point
  std::vector<Eigen::Vector3d> points;  // camera optical frame, m
  std::vector<int> left_rows;           // row of each point in the input left set
};

struct StereoOdometry::Frame {
  double t = 0;
  int64_t index = 0;                 // process() call count, for reference_age
  features::FeatureSet left, right;  // stereo-matched features, row k of both = one point
  std::vector<Eigen::Vector3d> points;
  std::vector<int64_t> track_ids;
  Eigen::Isometry3d T_odom_base = Eigen::Isometry3d::Identity();  // the pose reported for it
  Matrix6d pose_cov_body = Matrix6d::Zero();                      // its accumulated covariance
  Matrix6d cov_since_reference = Matrix6d::Zero();  // of its pose relative to the reference it was measured against
};

namespace {
/// Scales the content-sized pixel options to the camera (see reference_focal_px).
StereoOdometryOptions scaled_to_camera(StereoOdometryOptions o, const StereoCalibration& calibration) {
  o.validate();
  if (o.reference_focal_px > 0 && calibration.fx > 0) {
    const double s = calibration.fx / o.reference_focal_px;
    o.search_radius_px *= s;
    o.circle_radius_px = std::max(1.5, o.circle_radius_px * s);
    o.estimator.inlier_threshold_px = std::max(0.5, o.estimator.inlier_threshold_px * s);
    if (o.features.bucketing.cell_size_px > 0)
      o.features.bucketing.cell_size_px = std::max(8, int(std::lround(o.features.bucketing.cell_size_px * s)));
  }
  return o;
}
}  // namespace

StereoOdometry::StereoOdometry(const StereoCalibration& calibration, StereoOdometryOptions options)
    : calibration_(calibration),
      options_(scaled_to_camera(std::move(options), calibration)),
      extractor_(options_.features),
      estimator_(options_.estimator),
      kalman_(options_.kalman),
      T_odom_base_(options_.initial_pose) {
  if (!(calibration.fx > 0) || !(calibration.fy > 0) || !(calibration.baseline_m > 0) ||
      !std::isfinite(calibration.cx) || !std::isfinite(calibration.cy))
    throw InputError("calibration", "fx/fy/baseline", "rectified calibration needs fx, fy, baseline > 0");
  camera_ = {calibration.fx, calibration.fy, calibration.cx, calibration.cy, calibration.baseline_m};
  base_threshold_ = extractor_.surf_threshold();
}

StereoOdometry::~StereoOdometry() = default;

void StereoOdometry::adapt_threshold(double detections_per_image) {
  if (options_.target_detections <= 0 || base_threshold_ <= 0) return;
  // Detections fall roughly in proportion to the threshold over the useful range; a damped
  // multiplicative step keeps the loop stable when a single frame is unusual (a blank view).
  const double ratio = std::clamp(detections_per_image / options_.target_detections, 0.5, 2.0);
  const double next = std::clamp(extractor_.surf_threshold() * ratio,
                                 base_threshold_ * options_.min_threshold_fraction, base_threshold_);
  extractor_.set_surf_threshold(next);
}

void StereoOdometry::reset() {
  previous_.reset();
  reference_.reset();
  last_tracked_.reset();
  kalman_.reset();
}

StereoOdometry::StereoPoints StereoOdometry::triangulate(const features::FeatureSet& fl,
                                                         const features::FeatureSet& fr) const {
  features::StereoMatchOptions so = options_.stereo;
  so.min_disparity = std::max(so.min_disparity, camera_.fx * camera_.baseline / options_.max_depth_m);
  so.max_disparity = std::min(so.max_disparity, camera_.fx * camera_.baseline / options_.min_depth_m);
  const auto stereo = features::match_stereo(fl, fr, so);
  StereoPoints out;
  std::vector<int> ri;
  for (const auto& m : stereo) {
    const cv::Point2f pl = fl.keypoints[m.query].pt, pr = fr.keypoints[m.train].pt;
    const double d = pl.x - pr.x;
    const double Z = camera_.fx * camera_.baseline / d;
    const double v = 0.5 * (pl.y + pr.y);
    out.points.emplace_back((pl.x - camera_.cx) * Z / camera_.fx, (v - camera_.cy) * Z / camera_.fy, Z);
    out.left_rows.push_back(m.query);
    ri.push_back(m.train);
  }
  out.left = select_rows(fl, out.left_rows);
  out.right = select_rows(fr, ri);
  return out;
}

int StereoOdometry::reference_min_inliers() const {
  if (reference_first_inliers_ < 0) return options_.min_inliers;
  const double floor = std::ceil(options_.reference_min_inlier_fraction * reference_first_inliers_);
  return std::max(options_.min_inliers, int(floor));
}

size_t StereoOdometry::track_with_retry(const Frame& frame, const Frame& source, const Eigen::Isometry3d& prior,
                                        const Eigen::Isometry3d& no_motion, double radius,
                                        std::vector<std::pair<int, int>>* pairs, MotionEstimate* est,
                                        OdometryResult* r) {
  size_t num_corr = track(frame, source, prior, radius, pairs, est, &r->timings);
  if ((!est->success || est->num_inliers < options_.min_inliers) && !prior.isApprox(no_motion)) {
    // The constant-acceleration prior extrapolates the last motion; when the motion changes
    // abruptly (a multirotor reversing its yaw rate within one frame moves the image by 2 x
    // 0.08 rad x fx ~ 70 px against the prediction) the true matches fall outside the window.
    // Retry from "no motion since the previous frame" with a window wide enough for either
    // direction before giving up.
    std::vector<std::pair<int, int>> pairs2;
    MotionEstimate est2;
    const size_t num2 = track(frame, source, no_motion, 2.0 * radius, &pairs2, &est2, &r->timings);
    if (est2.success && est2.num_inliers > est->num_inliers) {
      pairs->swap(pairs2);
      *est = est2;
      num_corr = num2;
      r->retried = true;
    }
  }
  return num_corr;
}

size_t StereoOdometry::track(const Frame& frame, const Frame& source, const Eigen::Isometry3d& prior, double radius,
                             std::vector<std::pair<int, int>>* pairs, MotionEstimate* est, OdometryTimings* timings) {
  // ---- temporal matching L_{t-1} -> L_t around the positions predicted by `prior`
  auto t0 = Clock::now();
  std::vector<cv::Point2f> predicted(source.points.size());
  Eigen::Vector4d uv;
  for (size_t i = 0; i < predicted.size(); ++i) {
    if (project_stereo(camera_, prior, source.points[i], &uv))
      predicted[i] = cv::Point2f(float(uv[0]), float(uv[1]));
    else
      predicted[i] = cv::Point2f(NAN, NAN);
  }
  const auto temporal = features::match_in_window(source.left, frame.left, predicted, radius, options_.temporal);
  // ---- close the circle: R_t must match back to R_{t-1} of the same stereo point
  std::vector<int> cur_rows;
  std::vector<cv::Point2f> partner;
  for (const auto& m : temporal) {
    cur_rows.push_back(m.train);
    partner.push_back(source.right.keypoints[m.query].pt);
  }
  const features::FeatureSet cur_right = select_rows(frame.right, cur_rows);
  features::MatchOptions co;
  co.ratio = options_.circle_ratio;
  co.mutual = false;
  const auto back = features::match_in_window(cur_right, source.right, partner, options_.circle_radius_px, co);
  std::vector<int> back_of(cur_rows.size(), -1);
  for (const auto& b : back) back_of[b.query] = b.train;
  pairs->clear();
  for (size_t k = 0; k < temporal.size(); ++k)
    if (back_of[k] == temporal[k].query) pairs->emplace_back(temporal[k].query, temporal[k].train);
  timings->match_ms += ms_since(t0);

  // ---- motion
  t0 = Clock::now();
  std::vector<StereoCorrespondence> corr;
  corr.reserve(pairs->size());
  for (const auto& [i, j] : *pairs) {
    const auto& kl = frame.left.keypoints[j].pt;
    const auto& kr = frame.right.keypoints[j].pt;
    corr.push_back({source.points[i], Eigen::Vector2d(kl.x, kl.y), Eigen::Vector2d(kr.x, kr.y)});
  }
  *est = estimator_.estimate(camera_, corr, prior);
  timings->estimate_ms += ms_since(t0);
  return corr.size();
}

OdometryResult StereoOdometry::process(double t, const cv::Mat& left_in, const cv::Mat& right_in) {
  const auto t_start = Clock::now();
  if (!std::isfinite(t)) throw InputError("stereo frame", "t", "time is NaN/inf");
  if (have_time_ && !(t > last_t_))
    throw InputError("stereo frame", "t", "time must increase (got " + std::to_string(t) + " after " +
                                              std::to_string(last_t_) + ")");
  const cv::Mat left = to_gray(left_in, "left image"), right = to_gray(right_in, "right image");
  if (left.size() != right.size()) throw InputError("right image", "size", "left and right sizes differ");
  if (left.cols != calibration_.width || left.rows != calibration_.height)
    throw InputError("left image", "size",
                     "image is " + std::to_string(left.cols) + "x" + std::to_string(left.rows) +
                         " but the calibration is " + std::to_string(calibration_.width) + "x" +
                         std::to_string(calibration_.height));
  const double dt = have_time_ ? t - last_t_ : 0.0;

  OdometryResult r;
  r.t = t;
  // ---- features in both images
  auto frame = std::make_shared<Frame>();
  frame->t = t;
  frame->index = previous_ ? previous_->index + 1 : 0;
  const features::FeatureSet fl = extractor_.process(left);
  r.timings.detect_ms += extractor_.last_timings().detect_ms;
  r.timings.describe_ms += extractor_.last_timings().describe_ms;
  const int detected_left = extractor_.last_detected();
  const features::FeatureSet fr = extractor_.process(right);
  r.timings.detect_ms += extractor_.last_timings().detect_ms;
  r.timings.describe_ms += extractor_.last_timings().describe_ms;
  r.features_left = int(fl.size());
  r.features_right = int(fr.size());
  r.detected_left = detected_left;
  r.detector_threshold = extractor_.surf_threshold();
  adapt_threshold(0.5 * (detected_left + extractor_.last_detected()));

  // ---- stereo matching + triangulation
  auto t0 = Clock::now();
  StereoPoints stereo = triangulate(fl, fr);
  frame->left = std::move(stereo.left);
  frame->right = std::move(stereo.right);
  frame->points = std::move(stereo.points);
  frame->track_ids.assign(frame->points.size(), -1);
  r.stereo_matches = int(frame->points.size());
  r.timings.match_ms = ms_since(t0);  // track() adds the temporal and circular matching

  // ---- motion prior from the filter: the predicted base motion since the previous frame
  const Eigen::Isometry3d T_cam_base = options_.T_base_camera.inverse();
  // Camera motion T_cur_source (what the estimator solves for) of a base motion T_source_cur.
  auto camera_motion = [&](const Eigen::Isometry3d& T_source_cur) {
    return orthonormalized((T_cam_base * T_source_cur * options_.T_base_camera).inverse());
  };
  bool have_prediction = false;
  Eigen::Isometry3d D_pred = Eigen::Isometry3d::Identity();
  if (kalman_.initialized() && dt > 0) {
    kalman_.predict(dt);
    D_pred = exp_twist(kalman_.velocity(), dt);
    have_prediction = true;
  }

  // ---- motion: against the reference frame, else against the previous frame
  bool motion_ok = false;
  MotionEstimate est;
  std::vector<std::pair<int, int>> pairs;  // (source row, cur row)
  const Frame* source = nullptr;
  Matrix6d cov_since_reference = Matrix6d::Zero();  // of this frame's pose relative to reference_
  if (previous_) {
    const double radius = options_.search_radius_px * (lost_ ? 2.0 : 1.0);
    struct Attempt {
      bool ok = false;
      MotionEstimate est;
      std::vector<std::pair<int, int>> pairs;
      std::string reason;
      Eigen::Isometry3d T_odom_cur;  // the pose it gives (valid when ok)
      Matrix6d cov = Matrix6d::Zero();  // of the measurement, base frame (right perturbation)
    };
    const Matrix6d Ad_bc = adjoint(options_.T_base_camera);
    // The frame tracked last, when the previous one was lost (recovery, see recovery_max_gap_s).
    const Frame* recovery_source = lost_ && last_tracked_ && last_tracked_ != previous_ &&
                                           t - last_tracked_->t <= options_.recovery_max_gap_s
                                       ? last_tracked_.get()
                                       : nullptr;
    auto attempt = [&](const Frame& src) {
      const bool is_previous = &src == previous_.get();
      const bool is_recovery = &src == recovery_source;
      // Pose of the previous frame in the source (identity for the previous frame itself, kept
      // exact so frame-to-frame tracking is unchanged by the reference bookkeeping).
      const Eigen::Isometry3d T_src_prev =
          is_previous ? Eigen::Isometry3d::Identity() : Eigen::Isometry3d(src.T_odom_base.inverse() * previous_->T_odom_base);
      const Eigen::Isometry3d no_motion = is_previous ? Eigen::Isometry3d::Identity() : camera_motion(T_src_prev);
      // The lost frames hold the source's pose, so the prediction spans the whole gap.
      const Eigen::Isometry3d D_src =
          is_recovery ? exp_twist(kalman_.mean_velocity_over_last(t - src.t), t - src.t) : D_pred;
      const Eigen::Isometry3d prior = have_prediction ? camera_motion(T_src_prev * D_src) : no_motion;
      Attempt a;
      const size_t num_corr = track_with_retry(*frame, src, prior, no_motion, radius, &a.pairs, &a.est, &r);
      const int needed = is_previous || is_recovery ? options_.min_inliers : reference_min_inliers();
      const double span = t - src.t;
      if (!a.est.success || a.est.num_inliers < needed) {
        a.reason = "too few inliers (" + std::to_string(a.est.num_inliers) + " of " + std::to_string(num_corr) +
                   " circular matches, need " + std::to_string(needed) + ")";
      } else if (span > 0 && a.est.T_cur_prev.translation().norm() / span > options_.max_speed_mps) {
        a.reason = "implausible motion (" + std::to_string(a.est.T_cur_prev.translation().norm() / span) + " m/s)";
      } else {
        a.ok = true;
        a.T_odom_cur =
            orthonormalized(src.T_odom_base * options_.T_base_camera * a.est.T_cur_prev.inverse() * T_cam_base);
        a.cov = Ad_bc * a.est.covariance * Ad_bc.transpose();  // sign flip cancels in a covariance
      }
      return a;
    };
    Attempt chosen;
    if (recovery_source) {
      Attempt recovered = attempt(*recovery_source);
      if (recovered.ok) {
        chosen = std::move(recovered);
        source = recovery_source;
        r.recovered = true;
      }
    }
    // After a failed recovery the lost frame is the only source left (the thesis' reset).
    Attempt from_previous = source ? Attempt{} : attempt(*previous_);
    if (!source && reference_ && reference_ != previous_) {
      Attempt from_reference = attempt(*reference_);
      if (from_reference.ok && from_previous.ok) {
        // The frame-to-frame measurement guards the reference one: across a wide baseline the
        // near points stop matching first and the far ones that remain fix the rotation but
        // hardly the translation (experiment1 at 320x240: 0.17 m wrong with 71 inliers at
        // 0.37 px). Both give the current pose; they must agree within their covariances.
        const Eigen::Isometry3d E = from_previous.T_odom_cur.inverse() * from_reference.T_odom_cur;
        Vector6d d;
        d.head<3>() = E.translation();
        d.tail<3>() = rotation_vector(E.linear());
        const Eigen::Isometry3d D = previous_->T_odom_base.inverse() * from_previous.T_odom_cur;
        const Matrix6d Ad = adjoint(D.inverse());
        const Matrix6d S = Ad * previous_->cov_since_reference * Ad.transpose() + from_previous.cov + from_reference.cov;
        const double chi2 = d.dot(S.ldlt().solve(d));
        r.reference_chi2 = chi2;
        if (!(chi2 <= options_.reference_gate_chi2)) {
          from_reference.ok = false;
          from_reference.reason = "disagrees with the previous frame (chi2 " + std::to_string(chi2) + ")";
        }
      }
      if (from_reference.ok) {
        chosen = std::move(from_reference);
        source = reference_.get();
        cov_since_reference = chosen.cov;
      }
    }
    if (!source) {
      chosen = std::move(from_previous);
      if (chosen.ok) source = previous_.get();
    }
    motion_ok = chosen.ok;
    if (!motion_ok) r.status_reason = chosen.reason;
    est = chosen.est;
    pairs.swap(chosen.pairs);
    r.temporal_matches = int(pairs.size());
    r.inliers = est.num_inliers;
    r.rms_px = est.rms_px;
  }

  const bool first = !previous_ && !have_time_;
  if (motion_ok) {
    // ---- pose, covariance, filter
    const Eigen::Isometry3d T_src_cur = options_.T_base_camera * est.T_cur_prev.inverse() * T_cam_base;
    const Matrix6d Ad_bc = adjoint(options_.T_base_camera);
    r.delta_covariance = Ad_bc * est.covariance * Ad_bc.transpose();  // sign flip cancels in a covariance
    // The source's own uncertainty carried to the current frame, plus this measurement: while
    // the reference is kept, the covariance does not grow with the number of frames.
    const Matrix6d Ad_inv = adjoint(T_src_cur.inverse());
    pose_cov_body_ = Ad_inv * source->pose_cov_body * Ad_inv.transpose() + r.delta_covariance;
    T_odom_base_ = orthonormalized(source->T_odom_base * T_src_cur);
    const bool from_previous = source == previous_.get();
    const Eigen::Isometry3d D =
        from_previous ? T_src_cur : Eigen::Isometry3d(previous_->T_odom_base.inverse() * T_odom_base_);
    r.T_prev_cur = D;
    r.against_reference = !from_previous && !r.recovered;
    r.reference_age = int(frame->index - source->index);
    // A recovered motion spans the lost frames, whose poses were held: the filter sees the
    // velocity over the whole gap.
    const Eigen::Isometry3d D_filter = r.recovered ? T_src_cur : D;
    const double dt_filter = r.recovered ? t - source->t : dt;
    Vector6d z;
    z.head<3>() = D_filter.translation() / dt_filter;
    z.tail<3>() = rotation_vector(D_filter.linear()) / dt_filter;
    const Vector6d var = r.delta_covariance.diagonal() / (dt_filter * dt_filter);
    // A frame-to-frame motion is fused as the current velocity, as in the thesis; across a gap
    // the lag of the mean (a * gap / 2) is no longer small.
    if (r.recovered) kalman_.update_mean(z, var.cwiseMax(1e-8), dt_filter);
    else kalman_.update(z, var.cwiseMax(1e-8));
    for (size_t k = 0; k < pairs.size(); ++k)
      if (est.inliers[k]) frame->track_ids[pairs[k].second] = source->track_ids[pairs[k].first];
    r.status = lost_ && !r.recovered ? TrackingStatus::kReset : TrackingStatus::kOk;
    if (r.recovered)
      r.status_reason = "recovered: measured against the last tracked frame, " + std::to_string(r.reference_age) +
                        " frames back";
    else if (lost_)
      r.status_reason = "tracking re-established; pose continues from the last good pose";
    lost_ = false;
    consecutive_lost_ = 0;
  } else if (!first) {
    r.status = TrackingStatus::kLost;
    if (r.status_reason.empty()) r.status_reason = "no reference frame";
    lost_ = true;
    // The filter's velocity is the recovery's prior: keep it while a recovery can still come.
    ++consecutive_lost_;
    const bool recoverable = last_tracked_ && t - last_tracked_->t <= options_.recovery_max_gap_s;
    if (consecutive_lost_ >= 3 && !recoverable) kalman_.reset();
  }
  for (auto& id : frame->track_ids)
    if (id < 0) id = next_track_id_++;
  frame->T_odom_base = T_odom_base_;
  frame->pose_cov_body = pose_cov_body_;
  frame->cov_since_reference = cov_since_reference;

  // ---- keyframe selection
  bool keyframe = first || r.status == TrackingStatus::kReset;
  if (!keyframe && motion_ok) {
    const Eigen::Isometry3d rel = keyframe_.T_odom_base.inverse() * T_odom_base_;
    const double rot = Eigen::AngleAxisd(rel.linear()).angle();
    int kept = 0;
    if (!keyframe_.track_ids.empty()) {
      const std::unordered_set<int64_t> ids(keyframe_.track_ids.begin(), keyframe_.track_ids.end());
      for (size_t k = 0; k < pairs.size(); ++k)
        if (est.inliers[k] && ids.count(frame->track_ids[pairs[k].second])) ++kept;
    }
    // Overlap relative to how many keyframe tracks the first frame after it confirmed as
    // inliers (not all keyframe features are ever matchable).
    if (keyframe_reference_tracks_ < 0) keyframe_reference_tracks_ = kept;
    const double overlap = keyframe_reference_tracks_ <= 0 ? 0.0 : double(kept) / double(keyframe_reference_tracks_);
    keyframe = rel.translation().norm() > options_.keyframe_translation_m || rot > options_.keyframe_rotation_rad ||
               overlap < options_.keyframe_min_overlap;
  }
  if (keyframe && r.status != TrackingStatus::kLost) {
    store_keyframe(*frame, fl, fr, stereo.left_rows, r.detector_threshold);
    keyframe_reference_tracks_ = -1;
  }
  r.is_keyframe = keyframe && r.status != TrackingStatus::kLost;

  // ---- reference frame for the next one
  bool new_reference = !options_.reference_tracking || !motion_ok || source != reference_.get();
  if (!new_reference) {
    if (reference_first_inliers_ < 0) reference_first_inliers_ = est.num_inliers;
    const Eigen::Isometry3d T_ref_cur = reference_->T_odom_base.inverse() * T_odom_base_;
    new_reference = T_ref_cur.translation().norm() > options_.reference_max_translation_m ||
                    Eigen::AngleAxisd(T_ref_cur.linear()).angle() > options_.reference_max_rotation_rad;
  }
  // A lost frame becomes the reference too (thesis: tracking restarts from the frame after the
  // loss, the pose continues from the last good one); the frame after it is first matched
  // against last_tracked_ (recovery), which keeps the motion over the loss.
  if (new_reference) {
    reference_ = frame;
    reference_first_inliers_ = -1;
  }

  r.T_odom_base = T_odom_base_;
  const Matrix6d Ad_P = adjoint(T_odom_base_);
  r.pose_covariance = Ad_P * pose_cov_body_ * Ad_P.transpose();
  r.twist = kalman_.initialized() ? kalman_.velocity() : Vector6d::Zero();
  r.twist_covariance = Matrix6d::Zero();
  r.twist_covariance.diagonal() = kalman_.velocity_variance();

  if (motion_ok || first) last_tracked_ = frame;
  previous_ = std::move(frame);
  last_t_ = t;
  have_time_ = true;
  r.timings.total_ms = ms_since(t_start);
  return r;
}

void StereoOdometry::store_keyframe(const Frame& frame, const features::FeatureSet& fl, const features::FeatureSet& fr,
                                    const std::vector<int>& frame_rows_in_left, double threshold_used) {
  keyframe_.id = next_keyframe_id_++;
  keyframe_.t = frame.t;
  keyframe_.T_odom_base = frame.T_odom_base;
  keyframe_.T_base_camera = options_.T_base_camera;
  keyframe_.binary = frame.left.binary;
  if (!(threshold_used < base_threshold_)) {  // tracking ran at the configured threshold
    keyframe_.keypoints = frame.left.keypoints;
    keyframe_.descriptors = frame.left.descriptors.clone();
    keyframe_.points_camera = frame.points;
    keyframe_.track_ids = frame.track_ids;
    return;
  }
  // The adaptive threshold went below the configured one. The detector's extrema, bucketing and
  // strongest-N selection all rank by response, so the features whose response clears the
  // configured threshold are exactly the ones a fixed-threshold detector gives; matched among
  // themselves they reproduce the fixed-threshold stereo points, whatever the adaptation did.
  auto strong_rows = [&](const features::FeatureSet& s) {
    std::vector<int> rows;
    for (size_t k = 0; k < s.size(); ++k)
      if (s.keypoints[k].response >= float(base_threshold_)) rows.push_back(int(k));
    return rows;
  };
  const std::vector<int> strong_left = strong_rows(fl);
  const StereoPoints sig = triangulate(select_rows(fl, strong_left), select_rows(fr, strong_rows(fr)));
  // Track ids of the points tracking also used (same left feature), new ids for the others.
  std::vector<int64_t> id_of_left(fl.size(), -1);
  for (size_t k = 0; k < frame_rows_in_left.size(); ++k) id_of_left[frame_rows_in_left[k]] = frame.track_ids[k];
  keyframe_.keypoints = sig.left.keypoints;
  keyframe_.descriptors = sig.left.descriptors;
  keyframe_.points_camera = sig.points;
  keyframe_.track_ids.clear();
  for (const int row : sig.left_rows) {
    const int64_t id = id_of_left[strong_left[row]];
    keyframe_.track_ids.push_back(id >= 0 ? id : next_track_id_++);
  }
}

}  // namespace kestrel::stereo_odometry
