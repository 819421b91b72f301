// Analytic solid primitives of the synthetic worlds: exact ray intersection, exact signed
// distance and axis-aligned bounds, all in double precision.
//
// Every primitive is defined in its own local frame and placed with T_map_local (a rigid
// transform, metres, frame `map`: x forward at start, y left, z up):
//   kBox       centred at the local origin, half extents `size` (any orientation).
//   kCylinder  axis = local z, from z = 0 to z = size.z(), radius size.x() (capped).
//   kCapsule   axis = local z, total height size.z() (0..size.z()), radius size.x().
//   kEllipsoid centred at the local origin, semi-axes size.x/y/z (sphere: all equal).
// Ray directions need not be unit length: hit.t is the ray parameter (o + t d), so a ray
// whose direction has optical-z component 1 yields the depth z directly.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>

namespace kestrel::sim {

enum class PrimitiveType { kBox, kCylinder, kCapsule, kEllipsoid };

struct Primitive {
  PrimitiveType type = PrimitiveType::kBox;
  Eigen::Isometry3d T_map_local = Eigen::Isometry3d::Identity();
  Eigen::Vector3d size{0.5, 0.5, 0.5};  ///< metres; meaning per type (see above)
  int material = 0;                     ///< index into World::materials()
  int object = -1;                      ///< index of the world object this belongs to
  uint32_t texture_seed = 0;            ///< shifts the texture so equal objects differ
};

struct SurfaceHit {
  double t = 0.0;                   ///< ray parameter of the hit
  Eigen::Vector3d normal_map{0, 0, 1};  ///< unit outward normal, map frame
  Eigen::Vector2d uv{0, 0};         ///< surface coordinates in metres (texture lookup)
};

/// Nearest intersection with t in (t_min, t_max). Returns false when there is none.
bool intersect(const Primitive& prim, const Eigen::Vector3d& origin_map, const Eigen::Vector3d& dir_map,
               double t_min, double t_max, SurfaceHit* hit);

/// Exact signed Euclidean distance (m) from p to the surface: < 0 inside, > 0 outside.
double signed_distance(const Primitive& prim, const Eigen::Vector3d& p_map);

/// Tight-enough axis-aligned bounds in the map frame.
Eigen::AlignedBox3d bounds(const Primitive& prim);

/// Unsigned distance from p to the ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 = 1 (local frame),
/// computed by bisection on the Lagrange multiplier (error < 1e-7 m; spheres exact).
double distance_to_ellipsoid(const Eigen::Vector3d& radii, const Eigen::Vector3d& p_local);

}  // namespace kestrel::sim
