#include "kestrel/stereo_sim/primitives.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace kestrel::sim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kInf = std::numeric_limits<double>::infinity();

/// Smallest root of a t^2 + b t + c = 0 greater than t_min (numerically stable form).
bool quadratic_roots(double a, double b, double c, double* t0, double* t1) {
  if (a <= 0.0) return false;
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return false;
  const double sq = std::sqrt(disc);
  const double q = -0.5 * (b + std::copysign(sq, b));
  double r0 = q / a;
  double r1 = q != 0.0 ? c / q : r0;
  if (r0 > r1) std::swap(r0, r1);
  *t0 = r0;
  *t1 = r1;
  return true;
}

struct LocalHit {
  double t = kInf;
  Vector3d n_local{0, 0, 1};
  Vector2d uv{0, 0};
};

void consider(double t, double t_min, const Vector3d& n, const Vector2d& uv, LocalHit* best) {
  if (t > t_min && t < best->t) {
    best->t = t;
    best->n_local = n;
    best->uv = uv;
  }
}

void intersect_box(const Vector3d& h, const Vector3d& o, const Vector3d& d, double t_min, LocalHit* best) {
  double t_enter = -kInf, t_exit = kInf;
  int axis_enter = 0, axis_exit = 0;
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0.0) {
      if (std::abs(o[k]) > h[k]) return;
      continue;
    }
    const double inv = 1.0 / d[k];  // one division per axis: the slab test's main cost
    double ta = (-h[k] - o[k]) * inv;
    double tb = (h[k] - o[k]) * inv;
    if (ta > tb) std::swap(ta, tb);
    if (ta > t_enter) {
      t_enter = ta;
      axis_enter = k;
    }
    if (tb < t_exit) {
      t_exit = tb;
      axis_exit = k;
    }
  }
  if (t_enter > t_exit) return;
  const auto face_hit = [&](double t, int axis) {
    const Vector3d p = o + t * d;
    Vector3d n = Vector3d::Zero();
    n[axis] = p[axis] > 0 ? 1.0 : -1.0;
    const Vector2d uv = axis == 0 ? Vector2d(p.y(), p.z()) : axis == 1 ? Vector2d(p.x(), p.z())
                                                                      : Vector2d(p.x(), p.y());
    consider(t, t_min, n, uv, best);
  };
  if (t_enter > t_min) face_hit(t_enter, axis_enter);
  else face_hit(t_exit, axis_exit);
}

/// Infinite z-axis cylinder side, restricted to z in [z0, z1].
void intersect_side(double r, double z0, double z1, const Vector3d& o, const Vector3d& d, double t_min,
                    LocalHit* best) {
  const double a = d.x() * d.x() + d.y() * d.y();
  const double b = 2.0 * (o.x() * d.x() + o.y() * d.y());
  const double c = o.x() * o.x() + o.y() * o.y() - r * r;
  double t0, t1;
  if (!quadratic_roots(a, b, c, &t0, &t1)) return;
  for (double t : {t0, t1}) {
    const Vector3d p = o + t * d;
    if (p.z() < z0 || p.z() > z1) continue;
    consider(t, t_min, Vector3d(p.x() / r, p.y() / r, 0.0), Vector2d(std::atan2(p.y(), p.x()) * r, p.z()),
             best);
  }
}

void intersect_cap(double r, double z, double nz, const Vector3d& o, const Vector3d& d, double t_min,
                   LocalHit* best) {
  if (d.z() == 0.0) return;
  const double t = (z - o.z()) / d.z();
  const Vector3d p = o + t * d;
  if (p.x() * p.x() + p.y() * p.y() > r * r) return;
  consider(t, t_min, Vector3d(0, 0, nz), Vector2d(p.x(), p.y()), best);
}

void intersect_sphere(const Vector3d& centre, double r, const Vector3d& o, const Vector3d& d, double t_min,
                      LocalHit* best) {
  const Vector3d oc = o - centre;
  double t0, t1;
  if (!quadratic_roots(d.squaredNorm(), 2.0 * oc.dot(d), oc.squaredNorm() - r * r, &t0, &t1)) return;
  for (double t : {t0, t1}) {
    const Vector3d p = o + t * d;
    const Vector3d n = (p - centre) / r;
    consider(t, t_min, n, Vector2d(std::atan2(n.y(), n.x()) * r, p.z()), best);
  }
}

void intersect_ellipsoid(const Vector3d& radii, const Vector3d& o, const Vector3d& d, double t_min,
                         LocalHit* best) {
  const Vector3d os = o.cwiseQuotient(radii);
  const Vector3d ds = d.cwiseQuotient(radii);
  double t0, t1;
  if (!quadratic_roots(ds.squaredNorm(), 2.0 * os.dot(ds), os.squaredNorm() - 1.0, &t0, &t1)) return;
  const double r_xy = 0.5 * (radii.x() + radii.y());
  for (double t : {t0, t1}) {
    const Vector3d p = o + t * d;
    const Vector3d n = p.cwiseQuotient(radii.cwiseProduct(radii)).normalized();
    consider(t, t_min, n, Vector2d(std::atan2(p.y(), p.x()) * r_xy, p.z()), best);
  }
}

}  // namespace

bool intersect(const Primitive& prim, const Vector3d& origin_map, const Vector3d& dir_map, double t_min,
               double t_max, SurfaceHit* hit) {
  const Eigen::Matrix3d& R = prim.T_map_local.linear();
  const Vector3d o = R.transpose() * (origin_map - prim.T_map_local.translation());
  const Vector3d d = R.transpose() * dir_map;
  LocalHit best;
  best.t = t_max;
  const Vector3d& s = prim.size;
  switch (prim.type) {
    case PrimitiveType::kBox:
      intersect_box(s, o, d, t_min, &best);
      break;
    case PrimitiveType::kCylinder:
      intersect_side(s.x(), 0.0, s.z(), o, d, t_min, &best);
      intersect_cap(s.x(), 0.0, -1.0, o, d, t_min, &best);
      intersect_cap(s.x(), s.z(), 1.0, o, d, t_min, &best);
      break;
    case PrimitiveType::kCapsule: {
      const double r = s.x();
      intersect_side(r, r, s.z() - r, o, d, t_min, &best);
      intersect_sphere(Vector3d(0, 0, r), r, o, d, t_min, &best);
      intersect_sphere(Vector3d(0, 0, s.z() - r), r, o, d, t_min, &best);
      break;
    }
    case PrimitiveType::kEllipsoid:
      intersect_ellipsoid(s, o, d, t_min, &best);
      break;
  }
  if (!(best.t < t_max)) return false;
  if (hit) {
    hit->t = best.t;
    hit->normal_map = R * best.n_local;
    hit->uv = best.uv;
  }
  return true;
}

double distance_to_ellipsoid(const Vector3d& radii, const Vector3d& p_local) {
  // Closest point x_i = e_i^2 y_i / (e_i^2 + s); s is the root of
  // F(s) = sum (e_i y_i / (e_i^2 + s))^2 - 1, monotone on (-min e_i^2, inf).
  // Components exactly on a symmetry plane are nudged by 1e-8 m so the root stays
  // bracketed (and well conditioned); the distance is continuous, so the error is of
  // that order. Spheres use the closed form.
  if (radii.x() == radii.y() && radii.y() == radii.z()) return std::abs(p_local.norm() - radii.x());
  Vector3d y = p_local.cwiseAbs();
  for (int i = 0; i < 3; ++i) y[i] = std::max(y[i], 1e-8);
  const Vector3d e2 = radii.cwiseProduct(radii);
  const auto F = [&](double s) {
    double sum = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double q = radii[i] * y[i] / (e2[i] + s);
      sum += q * q;
    }
    return sum - 1.0;
  };
  const double f0 = F(0.0);
  if (f0 == 0.0) return 0.0;
  double lo, hi;
  if (f0 > 0.0) {
    lo = 0.0;
    hi = radii.maxCoeff() * y.norm();
  } else {
    lo = -e2.minCoeff();
    hi = 0.0;
  }
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    if (F(mid) > 0.0) lo = mid;
    else hi = mid;
  }
  const double s = 0.5 * (lo + hi);
  Vector3d x;
  for (int i = 0; i < 3; ++i) x[i] = e2[i] * y[i] / (e2[i] + s);
  return (x - y).norm();
}

double signed_distance(const Primitive& prim, const Vector3d& p_map) {
  const Vector3d p = prim.T_map_local.inverse() * p_map;
  const Vector3d& s = prim.size;
  switch (prim.type) {
    case PrimitiveType::kBox: {
      const Vector3d q = p.cwiseAbs() - s;
      return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
    }
    case PrimitiveType::kCylinder: {
      const double half = 0.5 * s.z();
      const Vector2d q(std::hypot(p.x(), p.y()) - s.x(), std::abs(p.z() - half) - half);
      return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
    }
    case PrimitiveType::kCapsule: {
      const double r = s.x();
      const double z = std::clamp(p.z(), r, std::max(r, s.z() - r));
      return (p - Vector3d(0, 0, z)).norm() - r;
    }
    case PrimitiveType::kEllipsoid: {
      const double dist = distance_to_ellipsoid(s, p);
      const bool inside = p.cwiseQuotient(s).squaredNorm() < 1.0;
      return inside ? -dist : dist;
    }
  }
  return kInf;
}

Eigen::AlignedBox3d bounds(const Primitive& prim) {
  Eigen::AlignedBox3d local;
  const Vector3d& s = prim.size;
  switch (prim.type) {
    case PrimitiveType::kBox:
    case PrimitiveType::kEllipsoid:
      local = Eigen::AlignedBox3d(-s, s);
      break;
    case PrimitiveType::kCylinder:
    case PrimitiveType::kCapsule:
      local = Eigen::AlignedBox3d(Vector3d(-s.x(), -s.x(), 0.0), Vector3d(s.x(), s.x(), s.z()));
      break;
  }
  Eigen::AlignedBox3d out;
  for (int i = 0; i < 8; ++i) {
    const Vector3d corner = local.corner(static_cast<Eigen::AlignedBox3d::CornerType>(i));
    out.extend(prim.T_map_local * corner);
  }
  return out;
}

}  // namespace kestrel::sim
