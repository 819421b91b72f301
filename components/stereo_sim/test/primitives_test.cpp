#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "kestrel/stereo_sim/primitives.h"
#include "kestrel/stereo_sim/trajectory.h"

using namespace kestrel::sim;
using Eigen::Vector3d;

namespace {

Primitive make(PrimitiveType type, const Vector3d& pos, const Vector3d& size, double yaw = 0.0, double pitch = 0.0,
               double roll = 0.0) {
  Primitive p;
  p.type = type;
  p.T_map_local = pose_from_xyz_ypr(pos, yaw, pitch, roll);
  p.size = size;
  return p;
}

}  // namespace

TEST(Primitives, BoxRayHitsNearFaceWithOutwardNormal) {
  const Primitive box = make(PrimitiveType::kBox, Vector3d(10, 0, 1), Vector3d(1, 2, 1));
  SurfaceHit hit;
  ASSERT_TRUE(intersect(box, Vector3d(0, 0.5, 1.2), Vector3d(2, 0, 0), 0.0, 1e9, &hit));
  EXPECT_NEAR(hit.t, 4.5, 1e-12);  // face at x = 9, direction length 2
  EXPECT_NEAR(hit.normal_map.x(), -1.0, 1e-12);
  EXPECT_FALSE(intersect(box, Vector3d(0, 2.5, 1), Vector3d(1, 0, 0), 0.0, 1e9, &hit));
  EXPECT_FALSE(intersect(box, Vector3d(0, 0, 1), Vector3d(1, 0, 0), 0.0, 8.0, &hit));  // beyond t_max
}

TEST(Primitives, RotatedBoxMatchesAnalyticDistance) {
  // A 45-degree yawed cube seen along x hits its vertical edge at x = c - h*sqrt(2).
  const Primitive box = make(PrimitiveType::kBox, Vector3d(5, 0, 0), Vector3d(1, 1, 1), M_PI / 4);
  SurfaceHit hit;
  ASSERT_TRUE(intersect(box, Vector3d(0, 0, 0), Vector3d(1, 0, 0), 0.0, 1e9, &hit));
  EXPECT_NEAR(hit.t, 5.0 - std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(signed_distance(box, Vector3d(0, 0, 0)), 5.0 - std::sqrt(2.0), 1e-12);
}

TEST(Primitives, SphereCylinderCapsuleAnalytic) {
  const Primitive sphere = make(PrimitiveType::kEllipsoid, Vector3d(0, 6, 2), Vector3d(1.5, 1.5, 1.5));
  SurfaceHit hit;
  ASSERT_TRUE(intersect(sphere, Vector3d(0, 0, 2), Vector3d(0, 1, 0), 0.0, 1e9, &hit));
  EXPECT_NEAR(hit.t, 4.5, 1e-12);
  EXPECT_NEAR(signed_distance(sphere, Vector3d(0, 0, 2)), 4.5, 1e-9);
  EXPECT_NEAR(signed_distance(sphere, Vector3d(0, 6, 2)), -1.5, 1e-9);
  const Primitive flat = make(PrimitiveType::kEllipsoid, Vector3d(0, 0, 0), Vector3d(2.0, 1.0, 0.5));
  EXPECT_NEAR(signed_distance(flat, Vector3d(0, 0, 0)), -0.5, 1e-6);  // centre: nearest along the short axis

  const Primitive cyl = make(PrimitiveType::kCylinder, Vector3d(3, 0, 0), Vector3d(0.5, 0.5, 2.0));
  ASSERT_TRUE(intersect(cyl, Vector3d(0, 0, 1), Vector3d(1, 0, 0), 0.0, 1e9, &hit));
  EXPECT_NEAR(hit.t, 2.5, 1e-12);
  ASSERT_TRUE(intersect(cyl, Vector3d(3.2, 0, 5), Vector3d(0, 0, -1), 0.0, 1e9, &hit));  // top cap
  EXPECT_NEAR(hit.t, 3.0, 1e-12);
  EXPECT_NEAR(hit.normal_map.z(), 1.0, 1e-12);
  EXPECT_FALSE(intersect(cyl, Vector3d(0, 0, 2.5), Vector3d(1, 0, 0), 0.0, 1e9, &hit));  // above
  EXPECT_NEAR(signed_distance(cyl, Vector3d(0, 0, 1)), 2.5, 1e-12);
  EXPECT_NEAR(signed_distance(cyl, Vector3d(3, 0, 3)), 1.0, 1e-12);
  EXPECT_NEAR(signed_distance(cyl, Vector3d(3.5 + 3, 0, 2 + 4)), 5.0, 1e-12);  // rim corner 3-4-5
  EXPECT_NEAR(signed_distance(cyl, Vector3d(3, 0, 1.9)), -0.1, 1e-12);

  const Primitive cap = make(PrimitiveType::kCapsule, Vector3d(0, 0, 0), Vector3d(0.25, 0.25, 1.8));
  EXPECT_NEAR(signed_distance(cap, Vector3d(0, 0, 2.8)), 1.0, 1e-12);
  EXPECT_NEAR(signed_distance(cap, Vector3d(1.25, 0, 1.0)), 1.0, 1e-12);
  ASSERT_TRUE(intersect(cap, Vector3d(0, 0, 5), Vector3d(0, 0, -1), 0.0, 1e9, &hit));
  EXPECT_NEAR(hit.t, 3.2, 1e-12);
}

TEST(Primitives, HitPointsLieOnTheSurfaceForRandomRays) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  const std::vector<Primitive> prims{
      make(PrimitiveType::kBox, Vector3d(0, 0, 0), Vector3d(1, 0.5, 2), 0.3, 0.2, 0.1),
      make(PrimitiveType::kCylinder, Vector3d(0, 0, -1), Vector3d(0.7, 0.7, 2.0), 0.0, 0.4, 0.0),
      make(PrimitiveType::kCapsule, Vector3d(0, 0, -1), Vector3d(0.3, 0.3, 2.0)),
      make(PrimitiveType::kEllipsoid, Vector3d(0, 0, 0), Vector3d(1.5, 0.8, 0.5), 0.5)};
  for (const Primitive& p : prims) {
    int hits = 0;
    for (int i = 0; i < 2000; ++i) {
      const Vector3d o = Vector3d(U(rng), U(rng), U(rng)).normalized() * 6.0;
      const Vector3d target(0.5 * U(rng), 0.5 * U(rng), 0.5 * U(rng));
      SurfaceHit hit;
      if (!intersect(p, o, (target - o) * 0.37, 0.0, 1e9, &hit)) continue;
      ++hits;
      const Vector3d x = o + hit.t * (target - o) * 0.37;
      EXPECT_NEAR(signed_distance(p, x), 0.0, 1e-9);
      EXPECT_NEAR(hit.normal_map.norm(), 1.0, 1e-9);
      // Outward normal: stepping along it leaves the solid.
      EXPECT_GT(signed_distance(p, x + 1e-4 * hit.normal_map), 0.0);
    }
    EXPECT_GT(hits, 1000);
  }
}

TEST(Primitives, EllipsoidDistanceMatchesDenseSurfaceSampling) {
  const Vector3d radii(2.0, 1.0, 0.5);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-3.0, 3.0);
  for (int i = 0; i < 20; ++i) {
    const Vector3d p(U(rng), U(rng), U(rng));
    double best = 1e9;
    for (int a = 0; a <= 400; ++a) {
      const double th = M_PI * a / 400;
      for (int b = 0; b < 800; ++b) {
        const double ph = 2 * M_PI * b / 800;
        const Vector3d s(radii.x() * std::sin(th) * std::cos(ph), radii.y() * std::sin(th) * std::sin(ph),
                         radii.z() * std::cos(th));
        best = std::min(best, (s - p).norm());
      }
    }
    const double d = distance_to_ellipsoid(radii, p);
    EXPECT_LE(d, best + 1e-9);      // never longer than a real surface point
    EXPECT_NEAR(d, best, 5e-3);     // sampling resolution ~ 8 mm
  }
  // On the axes: exact values.
  EXPECT_NEAR(distance_to_ellipsoid(radii, Vector3d(5, 0, 0)), 3.0, 1e-9);
  EXPECT_NEAR(distance_to_ellipsoid(radii, Vector3d(0, 0, 0.1)), 0.4, 1e-6);
}
