#include "kestrel/octomap_mapper/synthetic_scene.h"

#include <cmath>
#include <limits>
#include <random>

namespace kestrel::octomap_mapper {

SyntheticScene SyntheticScene::room() {
  SyntheticScene s;
  const double t = 0.3;  // wall thickness
  s.boxes.push_back({{-7, -5, -t}, {7, 5, 0}, true});        // floor
  s.boxes.push_back({{-7 - t, -5, 0}, {-7, 5, 3}, true});    // walls
  s.boxes.push_back({{7, -5, 0}, {7 + t, 5, 3}, true});
  s.boxes.push_back({{-7, -5 - t, 0}, {7, -5, 3}, true});
  s.boxes.push_back({{-7, 5, 0}, {7, 5 + t, 3}, false});     // a textureless wall
  s.boxes.push_back({{1.0, -1.5, 0}, {2.2, -0.4, 0.9}, true});  // crates / tables
  s.boxes.push_back({{-3.0, 1.0, 0}, {-1.8, 2.6, 1.4}, true});
  s.boxes.push_back({{3.5, 2.0, 0.7}, {5.0, 3.0, 0.8}, true});
  s.cylinders.push_back({{-1.0, -2.5}, 0.25, 0.0, 3.0, true});  // pillars
  s.cylinders.push_back({{4.0, -2.0}, 0.35, 0.0, 3.0, true});
  s.cylinders.push_back({{0.5, 3.0}, 0.2, 0.0, 2.2, true});
  return s;
}

namespace {

bool ray_box(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const SceneBox& b, double* t_hit) {
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    if (std::fabs(d[i]) < 1e-12) {
      if (o[i] < b.min[i] || o[i] > b.max[i]) return false;
      continue;
    }
    double a = (b.min[i] - o[i]) / d[i];
    double c = (b.max[i] - o[i]) / d[i];
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
    if (t0 > t1) return false;
  }
  *t_hit = t0;
  return t0 > 1e-9;
}

bool ray_cylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const SceneCylinder& c, double* t_hit) {
  const double ox = o.x() - c.centre.x(), oy = o.y() - c.centre.y();
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a < 1e-12) return false;
  const double b = 2 * (ox * d.x() + oy * d.y());
  const double cc = ox * ox + oy * oy - c.radius * c.radius;
  const double disc = b * b - 4 * a * cc;
  if (disc < 0) return false;
  const double t = (-b - std::sqrt(disc)) / (2 * a);
  if (t <= 1e-9) return false;
  const double z = o.z() + t * d.z();
  if (z < c.z_min || z > c.z_max) return false;  // caps are not needed for this scene
  *t_hit = t;
  return true;
}

}  // namespace

bool SyntheticScene::raycast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double* t,
                             bool* textured) const {
  double best = std::numeric_limits<double>::infinity();
  bool tex = false;
  double th;
  for (const SceneBox& b : boxes)
    if (ray_box(origin, dir, b, &th) && th < best) {
      best = th;
      tex = b.textured;
    }
  for (const SceneCylinder& c : cylinders)
    if (ray_cylinder(origin, dir, c, &th) && th < best) {
      best = th;
      tex = c.textured;
    }
  if (!std::isfinite(best)) return false;
  *t = best;
  *textured = tex;
  return true;
}

bool SyntheticScene::occupied(const Eigen::Vector3d& p) const {
  for (const SceneBox& b : boxes)
    if ((p.array() >= b.min.array()).all() && (p.array() <= b.max.array()).all()) return true;
  for (const SceneCylinder& c : cylinders)
    if (p.z() >= c.z_min && p.z() <= c.z_max && (p.head<2>() - c.centre).norm() <= c.radius) return true;
  return false;
}

DepthFrame SyntheticScene::render(const PinholeCamera& cam, const Eigen::Isometry3d& T_world_camera,
                                  uint32_t seed) const {
  DepthFrame f;
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  const Eigen::Vector3d origin = T_world_camera.translation();
  const Eigen::Matrix3d R = T_world_camera.linear();
  const int stride = std::max(1, cam.stride);
  for (int v = 0; v < cam.height; v += stride) {
    for (int u = 0; u < cam.width; u += stride) {
      const Eigen::Vector3d ray_cam((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      const Eigen::Vector3d dir_world = (R * ray_cam).normalized();
      // Nothing usable along this pixel: free up to the camera's depth limit, like stereo_depth's
      // no-return rays of a large invalid region.
      const Eigen::Vector3f no_return = (ray_cam.normalized() * cam.max_depth).cast<float>();
      double t;
      bool textured;
      if (!raycast(origin, dir_world, &t, &textured) || !textured) {
        f.free_rays.push_back(no_return);
        continue;
      }
      // Depth along the optical axis, perturbed through disparity like a stereo matcher.
      double z = t * dir_world.dot(R.col(2));
      if (z > cam.max_depth || z <= 0.0) {
        f.free_rays.push_back(no_return);
        continue;
      }
      if (cam.disparity_sigma > 0.0) {
        const double disparity = cam.fx * cam.baseline / z + cam.disparity_sigma * noise(rng);
        if (disparity <= 0.1) {
          f.free_rays.push_back(no_return);
          continue;
        }
        z = cam.fx * cam.baseline / disparity;
      }
      f.points.push_back((ray_cam * z).cast<float>());
    }
  }
  return f;
}

Eigen::Isometry3d camera_pose_looking(const Eigen::Vector3d& position, double yaw, double pitch) {
  // Body (x forward, y left, z up) rotated by yaw about z and pitch about y; optical = body * R_bo.
  Eigen::Matrix3d R_body_optical;
  R_body_optical << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const Eigen::Matrix3d R_world_body =
      (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()))
          .toRotationMatrix();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R_world_body * R_body_optical;
  T.translation() = position;
  return T;
}

}  // namespace kestrel::octomap_mapper
