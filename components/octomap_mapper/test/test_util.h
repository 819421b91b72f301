// Helpers shared by the octomap_mapper tests.
#pragma once

#include <Eigen/Geometry>
#include <octomap/OcTree.h>

#include <random>
#include <vector>

#include "kestrel/octomap_mapper/synthetic_scene.h"

namespace kestrel::octomap_mapper::testing {

inline octomap::point3d to_point(const Eigen::Vector3d& p) {
  return octomap::point3d(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
}

/// A tree with the mapper's default sensor model.
inline std::unique_ptr<octomap::OcTree> make_tree(double resolution = 0.1) {
  auto t = std::make_unique<octomap::OcTree>(resolution);
  t->setProbHit(0.7);
  t->setProbMiss(0.4);
  t->setClampingThresMin(0.1192);
  t->setClampingThresMax(0.971);
  return t;
}

/// Random endpoints around `origin`, some beyond `far` metres, some clustered on a plane so that
/// saturated free space gets pruned and later expanded again.
inline std::vector<octomap::point3d> random_cloud(std::mt19937& rng, const octomap::point3d& origin, size_t n,
                                                  double far) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<octomap::point3d> pts;
  pts.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector3d d(u(rng), u(rng), u(rng) * 0.5);
    if (d.norm() < 1e-3) continue;
    d.normalize();
    double r = (u(rng) + 1.0) * 0.5 * far * 1.3;
    if (i % 3 == 0) {  // a wall at x = origin.x + 4
      d = Eigen::Vector3d(4.0, u(rng) * 3.0, u(rng) * 1.5);
      r = d.norm();
      d.normalize();
    }
    pts.push_back(origin + to_point(d * r));
  }
  return pts;
}

/// A rendered frame of the synthetic room in map coordinates (float, as the mapper does it), plus
/// free-ray ends beyond max range for OctoMap's reference insertion.
struct MapFrame {
  std::vector<octomap::point3d> points;
  std::vector<octomap::point3d> free_ends;
  octomap::point3d origin;
};

inline MapFrame frame_in_map(const DepthFrame& f, const Eigen::Isometry3d& T, double max_range) {
  MapFrame m;
  for (const auto& p : f.points) m.points.push_back(to_point(T * p.cast<double>()));
  const double len = 2.0 * max_range + 1.0;
  for (const auto& d : f.free_rays) m.free_ends.push_back(to_point(T * (d.cast<double>() / d.norm() * len)));
  m.origin = to_point(T.translation());
  return m;
}

/// OctoMap's own insertion of a frame (endpoints + free rays as too-far endpoints).
inline void octomap_insert(octomap::OcTree& tree, const MapFrame& f, double max_range) {
  octomap::Pointcloud cloud;
  cloud.reserve(f.points.size() + f.free_ends.size());
  for (const auto& p : f.points) cloud.push_back(p);
  for (const auto& p : f.free_ends) cloud.push_back(p);
  tree.insertPointCloud(cloud, f.origin, max_range, false, false);
}

inline std::vector<Eigen::Isometry3d> room_trajectory(int n) {
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < n; ++i) {
    const double s = n > 1 ? double(i) / (n - 1) : 0.0;
    poses.push_back(camera_pose_looking(Eigen::Vector3d(-4.0 + 6.0 * s, -1.0 + 1.5 * s, 1.2 + 0.2 * s),
                                        -0.6 + 1.8 * s, 0.1 * std::sin(3 * s)));
  }
  return poses;
}

}  // namespace kestrel::octomap_mapper::testing
