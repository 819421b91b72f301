#include "kestrel/graph_slam/synthetic.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

namespace kestrel::graph_slam {

SyntheticSequence make_synthetic_sequence(const SyntheticWorldOptions& o) {
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  struct Landmark {
    Eigen::Vector3d p;
    cv::Mat descriptor;
  };
  std::vector<Landmark> landmarks(o.landmarks);
  const int bytes = 32;
  for (auto& l : landmarks) {
    const double angle = 2 * M_PI * uni(rng);
    const double side = uni(rng) < 0.5 ? -1 : 1;
    const double r = o.path_radius + side * (o.band_inner + (o.band_outer - o.band_inner) * uni(rng));
    l.p = Eigen::Vector3d(r * std::cos(angle), r * std::sin(angle), -2.0 + 4.0 * uni(rng));
    if (o.binary) {
      l.descriptor = cv::Mat(1, bytes, CV_8U);
      for (int k = 0; k < bytes; ++k) l.descriptor.at<uint8_t>(0, k) = static_cast<uint8_t>(rng() & 0xff);
    } else {
      l.descriptor = cv::Mat(1, o.descriptor_dim, CV_32F);
      for (int k = 0; k < o.descriptor_dim; ++k) l.descriptor.at<float>(0, k) = static_cast<float>(gauss(rng));
      cv::normalize(l.descriptor, l.descriptor);
    }
  }
  const Eigen::Isometry3d T_bc = default_base_to_camera();
  const int n = static_cast<int>(std::round(o.keyframes_per_lap * o.laps));
  SyntheticSequence seq;
  Eigen::Isometry3d T_odom = Eigen::Isometry3d::Identity(), T_prev_gt = Eigen::Isometry3d::Identity();
  for (int k = 0; k < n; ++k) {
    const double phi = 2 * M_PI * k / o.keyframes_per_lap;
    Eigen::Isometry3d T_wb = Eigen::Isometry3d::Identity();
    T_wb.translation() = Eigen::Vector3d(o.path_radius * std::sin(phi), o.path_radius * (1 - std::cos(phi)), 0.0);
    T_wb.linear() = Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitZ()).toRotationMatrix();  // heading along the circle
    if (k == 0) {
      T_odom = T_wb;
    } else {
      Eigen::Isometry3d delta = T_prev_gt.inverse() * T_wb;
      Eigen::Isometry3d noise = Eigen::Isometry3d::Identity();
      noise.translation() = o.odom_sigma_translation * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
      const Eigen::Vector3d w = o.odom_sigma_rotation * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
      if (w.norm() > 0) noise.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
      T_odom = T_odom * delta * noise;
    }
    T_prev_gt = T_wb;
    Keyframe kf;
    kf.id = k;
    kf.stamp = 0.5 * k;
    kf.T_odom_base = T_odom;
    Matrix6d cov = Matrix6d::Zero();
    cov.diagonal() << std::pow(o.odom_sigma_translation, 2) * Eigen::Vector3d::Ones(),
        std::pow(o.odom_sigma_rotation, 2) * Eigen::Vector3d::Ones();
    kf.covariance = k == 0 ? Matrix6d::Zero() : cov;
    const Eigen::Isometry3d T_cw = (T_wb * T_bc).inverse();
    struct Obs {
      double depth;
      int landmark;
      cv::Point2f px;
      Eigen::Vector3d pc;
    };
    std::vector<Obs> obs;
    for (int i = 0; i < o.landmarks; ++i) {
      const Eigen::Vector3d pc = T_cw * landmarks[i].p;
      if (pc.z() < 0.5 || pc.z() > 30) continue;
      const double u = o.camera.fx * pc.x() / pc.z() + o.camera.cx + o.pixel_noise * gauss(rng);
      const double v = o.camera.fy * pc.y() / pc.z() + o.camera.cy + o.pixel_noise * gauss(rng);
      if (u < 0 || v < 0 || u >= o.image_width || v >= o.image_height) continue;
      obs.push_back({pc.z(), i, cv::Point2f(static_cast<float>(u), static_cast<float>(v)), pc});
    }
    std::shuffle(obs.begin(), obs.end(), rng);
    if (static_cast<int>(obs.size()) > o.max_features) obs.resize(o.max_features);
    kf.descriptors = cv::Mat(static_cast<int>(obs.size()), o.binary ? bytes : o.descriptor_dim, o.binary ? CV_8U : CV_32F);
    for (size_t j = 0; j < obs.size(); ++j) {
      kf.keypoints.emplace_back(obs[j].px, 10.f);
      // Stereo depth noise grows with depth squared (1 px disparity noise, 0.11 m baseline).
      const double z_sigma = obs[j].depth * obs[j].depth / (o.camera.fx * 0.11) * 0.3;
      const Eigen::Vector3d noisy = obs[j].pc * (1.0 + z_sigma * gauss(rng) / obs[j].depth);
      kf.points_camera.emplace_back(static_cast<float>(noisy.x()), static_cast<float>(noisy.y()),
                                    static_cast<float>(noisy.z()));
      cv::Mat row = kf.descriptors.row(static_cast<int>(j));
      landmarks[obs[j].landmark].descriptor.copyTo(row);
      if (o.binary) {
        for (int b = 0; b < bytes * 8; ++b)
          if (uni(rng) < o.descriptor_noise) row.at<uint8_t>(0, b / 8) ^= static_cast<uint8_t>(1u << (b % 8));
      } else {
        for (int d = 0; d < o.descriptor_dim; ++d) row.at<float>(0, d) += static_cast<float>(o.descriptor_noise * gauss(rng));
        cv::normalize(row, row);
      }
    }
    seq.keyframes.push_back(std::move(kf));
    StampedPose gt;
    gt.t = 0.5 * k;
    gt.T_world_body = T_wb;
    seq.ground_truth.push_back(gt);
  }
  return seq;
}

}  // namespace kestrel::graph_slam
