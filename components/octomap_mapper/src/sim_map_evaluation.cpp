#include "kestrel/octomap_mapper/sim_map_evaluation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include "kestrel/common/error.h"
#include "kestrel/stereo_sim/primitives.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/trajectory.h"

namespace kestrel::octomap_mapper {
namespace {

using Clock = std::chrono::steady_clock;
using octomap::OcTreeKey;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

uint64_t pack(const OcTreeKey& k) {
  return static_cast<uint64_t>(k[0]) | static_cast<uint64_t>(k[1]) << 16 | static_cast<uint64_t>(k[2]) << 32;
}
OcTreeKey unpack(uint64_t c) {
  return OcTreeKey(static_cast<uint16_t>(c & 0xFFFF), static_cast<uint16_t>((c >> 16) & 0xFFFF),
                   static_cast<uint16_t>((c >> 32) & 0xFFFF));
}

/// Static geometry with per-primitive bounds, so point queries skip far primitives.
class StaticTruth {
 public:
  StaticTruth(const sim::World& world, double margin) : world_(world) {
    for (const sim::Primitive& p : world.static_primitives()) {
      Eigen::AlignedBox3d b = sim::bounds(p);
      b.min().array() -= margin;
      b.max().array() += margin;
      boxes_.push_back(b);
    }
  }
  bool occupied(const Eigen::Vector3d& p) const {
    if (world_.ground_material() >= 0 && p.z() < world_.ground_height()) return true;
    const auto& prims = world_.static_primitives();
    for (size_t i = 0; i < prims.size(); ++i)
      if (boxes_[i].contains(p) && sim::signed_distance(prims[i], p) < 0.0) return true;
    return false;
  }
  /// Index of the static primitive whose surface p lies on (-1: ground or none).
  int surface_primitive(const Eigen::Vector3d& p, double tol) const {
    const auto& prims = world_.static_primitives();
    int best = -1;
    double best_d = tol;
    for (size_t i = 0; i < prims.size(); ++i) {
      if (!boxes_[i].contains(p)) continue;
      const double d = std::abs(sim::signed_distance(prims[i], p));
      if (d <= best_d) {
        best_d = d;
        best = static_cast<int>(i);
      }
    }
    return best;
  }

 private:
  const sim::World& world_;
  std::vector<Eigen::AlignedBox3d> boxes_;
};

/// "Within one voxel" of static geometry: some centre of the 3x3x3 neighbourhood is inside it.
/// Memoised per voxel because neighbourhoods of adjacent voxels overlap 18 of 27 centres.
class NearStatic {
 public:
  NearStatic(const StaticTruth& truth, const octomap::OcTree& tree) : truth_(truth), tree_(tree) {}
  bool operator()(const OcTreeKey& k) {
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const OcTreeKey n(static_cast<uint16_t>(k[0] + dx), static_cast<uint16_t>(k[1] + dy),
                            static_cast<uint16_t>(k[2] + dz));
          if (centre_occupied(n)) return true;
        }
    return false;
  }

 private:
  bool centre_occupied(const OcTreeKey& k) {
    const uint64_t c = pack(k);
    auto it = cache_.find(c);
    if (it != cache_.end()) return it->second;
    const octomap::point3d p = tree_.keyToCoord(k);
    const bool occ = truth_.occupied(Eigen::Vector3d(p.x(), p.y(), p.z()));
    cache_.emplace(c, occ);
    return occ;
  }
  const StaticTruth& truth_;
  const octomap::OcTree& tree_;
  std::unordered_map<uint64_t, bool> cache_;
};

bool textureless(const sim::Material& m) { return m.pattern == sim::TexturePattern::kUniform || m.contrast <= 0.0; }

bool map_occupied(const octomap::OcTree& tree, const OcTreeKey& k) {
  const octomap::OcTreeNode* n = tree.search(k);
  return n && tree.isNodeOccupied(n);
}

struct Tracked {
  bool person_present = true;  // a person is within the margin at the latest update
  int clear_view_updates = 0;  // since the person left
  bool textureless_background = false;
  bool background_known = false;
  bool rehit = false;          // a stereo endpoint fell into it again after the person left
};

}  // namespace

bool static_occupied(const sim::World& world, const Eigen::Vector3d& p_map) {
  return StaticTruth(world, 0.0).occupied(p_map);
}

SimMapEvalResult evaluate_sim_map(const sim::World& world, const SimMapEvalOptions& options,
                                  const std::function<void(size_t, size_t)>& progress) {
  if (!(options.rate_hz > 0.0) || !std::isfinite(options.rate_hz))
    throw std::invalid_argument("evaluate_sim_map: rate_hz must be > 0");
  if (options.width < 32 || options.height < 32) throw std::invalid_argument("evaluate_sim_map: image too small");
  if (!(options.mapper.max_range > 0.0)) throw std::invalid_argument("evaluate_sim_map: max_range must be > 0");
  std::unique_ptr<sim::ScriptedTrajectory> trajectory;
  try {
    trajectory = std::make_unique<sim::ScriptedTrajectory>(world.trajectory());
  } catch (const std::invalid_argument& e) {
    throw InputError(world.name(), "trajectory", e.what());
  }
  double duration = trajectory->duration();
  if (options.max_duration_s >= 0.0) duration = std::min(duration, options.max_duration_s);
  const size_t frames = static_cast<size_t>(std::floor(duration * options.rate_hz + 1e-9)) + 1;

  const StereoCalibration calib = sim::default_sim_calibration(options.width, options.height);
  sim::RenderOptions render_options;
  render_options.threads = options.render_threads;
  sim::StereoRenderer renderer(world, calib, render_options);
  stereo::StereoDepthOptions depth_options = options.depth;
  depth_options.cloud.max_range_m = options.mapper.max_range;
  const stereo::StereoDepth stereo_depth(calib, depth_options);
  Mapper mapper(options.mapper);
  const double res = mapper.tree().getResolution();
  const double max_range = options.mapper.max_range;
  const double margin = options.person_margin_voxels * res;
  const StaticTruth truth(world, res);
  const Eigen::Matrix3d R_body_optical = sim::R_body_optical();

  SimMapEvalResult result;
  result.world = world.name();
  result.frames = frames;
  std::unordered_set<uint64_t> seen_surface;
  std::unordered_map<uint64_t, Tracked> tracked;
  std::unordered_set<uint64_t> ever_person;
  ClearingStats& cs = result.clearing;

  auto person_distance = [&](const std::vector<sim::Primitive>& people, const Eigen::Vector3d& p) {
    double d = std::numeric_limits<double>::infinity();
    for (const sim::Primitive& prim : people) d = std::min(d, sim::signed_distance(prim, p));
    return d;
  };
  auto finish_voxel = [&](const Tracked& v, bool cleared) {
    ++cs.checked;
    if (v.rehit) {
      ++cs.rehit;
    } else {
      const int n = v.clear_view_updates;
      (cleared ? cs.max_updates_without_rehit : cs.max_pending_without_rehit) =
          std::max(cleared ? cs.max_updates_without_rehit : cs.max_pending_without_rehit, n);
    }
    if (v.textureless_background) ++cs.textureless_checked;
    if (!cleared) {
      ++cs.not_cleared;
      cs.max_pending_updates = std::max(cs.max_pending_updates, v.clear_view_updates);
      return;
    }
    ++cs.cleared;
    cs.max_updates_to_clear = std::max(cs.max_updates_to_clear, v.clear_view_updates);
    if (cs.histogram.size() <= static_cast<size_t>(v.clear_view_updates)) cs.histogram.resize(v.clear_view_updates + 1);
    ++cs.histogram[v.clear_view_updates];
    if (v.textureless_background) {
      ++cs.textureless_cleared;
      cs.textureless_max_updates = std::max(cs.textureless_max_updates, v.clear_view_updates);
    }
  };

  for (size_t f = 0; f < frames; ++f) {
    const double t = std::min(duration, static_cast<double>(f) / options.rate_hz);
    const Eigen::Isometry3d T_map_body = trajectory->pose(t);
    Eigen::Isometry3d T_map_optical = T_map_body;
    T_map_optical.linear() = T_map_body.linear() * R_body_optical;

    auto t0 = Clock::now();
    const sim::StereoFrame frame = renderer.render(T_map_body, t);
    result.render_s += seconds_since(t0);
    t0 = Clock::now();
    const stereo::StereoDepthOutput depth = stereo_depth.process(frame.left, frame.right);
    result.depth_s += seconds_since(t0);
    std::vector<Eigen::Vector3f> points, rays;
    points.reserve(depth.cloud.points.size());
    for (const auto& p : depth.cloud.points) points.emplace_back(p.x, p.y, p.z);
    for (const auto& r : depth.cloud.free_rays) rays.emplace_back(r.x, r.y, r.z);
    result.points += points.size();
    result.free_rays += rays.size();
    t0 = Clock::now();
    mapper.insert(points, rays, T_map_optical, -1);
    result.map_s += seconds_since(t0);
    const octomap::OcTree& tree = mapper.tree();

    t0 = Clock::now();
    const std::vector<sim::Primitive> people = world.dynamic_primitives(t);
    // Static surfaces seen within max range: the exact first hit of every pixel ray.
    const Eigen::Vector3d origin = T_map_body.translation();
    for (int v = 0; v < frame.depth.rows; ++v) {
      const float* row = frame.depth.ptr<float>(v);
      for (int u = 0; u < frame.depth.cols; ++u) {
        const double z = row[u];
        if (!std::isfinite(z)) continue;
        const Eigen::Vector3d ray_opt((u - calib.cx) / calib.fx, (v - calib.cy) / calib.fy, 1.0);
        if (z * ray_opt.norm() > max_range) continue;
        const Eigen::Vector3d hit = origin + T_map_optical.linear() * (ray_opt * z);
        if (!people.empty() && person_distance(people, hit) < 1e-3) continue;
        OcTreeKey k;
        if (tree.coordToKeyChecked(octomap::point3d(hit.x(), hit.y(), hit.z()), k)) seen_surface.insert(pack(k));
      }
    }

    if (!people.empty() || !tracked.empty()) {
      NearStatic near_static(truth, tree);
      // Voxels holding a stereo endpoint of this frame (same float transform as the mapper's).
      std::unordered_set<uint64_t> frame_hits;
      frame_hits.reserve(points.size());
      for (const Eigen::Vector3f& p : points) {
        const Eigen::Vector3d pm = T_map_optical * p.cast<double>();
        OcTreeKey k;
        if (tree.coordToKeyChecked(octomap::point3d(static_cast<float>(pm.x()), static_cast<float>(pm.y()),
                                                    static_cast<float>(pm.z())),
                                   k))
          frame_hits.insert(pack(k));
      }
      // New person voxels: occupied map voxels at the people's current positions, away from static geometry.
      for (const sim::Person& person : world.people()) {
        const Eigen::Vector2d xy = person.position(t);
        const double r = person.radius + margin;
        const Eigen::Vector3d lo(xy.x() - r, xy.y() - r, world.ground_height());
        const Eigen::Vector3d hi(xy.x() + r, xy.y() + r, world.ground_height() + person.height + margin);
        OcTreeKey klo, khi;
        if (!tree.coordToKeyChecked(octomap::point3d(lo.x(), lo.y(), lo.z()), klo) ||
            !tree.coordToKeyChecked(octomap::point3d(hi.x(), hi.y(), hi.z()), khi))
          continue;
        for (unsigned kz = klo[2]; kz <= khi[2]; ++kz)
          for (unsigned ky = klo[1]; ky <= khi[1]; ++ky)
            for (unsigned kx = klo[0]; kx <= khi[0]; ++kx) {
              const OcTreeKey k(static_cast<uint16_t>(kx), static_cast<uint16_t>(ky), static_cast<uint16_t>(kz));
              if (!map_occupied(tree, k)) continue;
              const octomap::point3d c = tree.keyToCoord(k);
              if (person_distance(people, Eigen::Vector3d(c.x(), c.y(), c.z())) > margin) continue;
              if (near_static(k)) continue;
              tracked[pack(k)] = Tracked{};
              ever_person.insert(pack(k));
            }
      }
      // Follow every tracked voxel: person still there, in clear view, cleared?
      const Eigen::Isometry3d T_optical_map = T_map_optical.inverse();
      for (auto it = tracked.begin(); it != tracked.end();) {
        Tracked& tv = it->second;
        const octomap::point3d c3 = tree.keyToCoord(unpack(it->first));
        const Eigen::Vector3d c(c3.x(), c3.y(), c3.z());
        if (person_distance(people, c) <= margin) {
          if (!map_occupied(tree, unpack(it->first))) {  // cleared before the person even left
            it = tracked.erase(it);
            continue;
          }
          tv = Tracked{};  // the person is (back) here: the voxel may legitimately be occupied
          ++it;
          continue;
        }
        tv.person_present = false;
        const Eigen::Vector3d pc = T_optical_map * c;
        const double range = pc.norm();
        if (pc.z() > 0.0 && range <= max_range - res) {
          const double uf = calib.fx * pc.x() / pc.z() + calib.cx, vf = calib.fy * pc.y() / pc.z() + calib.cy;
          const int u = static_cast<int>(std::lround(uf)), v = static_cast<int>(std::lround(vf));
          if (u >= 0 && v >= 0 && u < frame.depth.cols && v < frame.depth.rows) {
            const double gt_depth = frame.depth.at<float>(v, u);
            if (!std::isfinite(gt_depth) || gt_depth >= pc.z() + res) {
              ++tv.clear_view_updates;
              if (!tv.background_known) {
                tv.background_known = true;
                const Eigen::Vector3d ray_opt((u - calib.cx) / calib.fx, (v - calib.cy) / calib.fy, 1.0);
                if (!std::isfinite(gt_depth) || gt_depth * ray_opt.norm() > max_range) {
                  tv.textureless_background = true;  // nothing within range behind it: no stereo depth
                } else {
                  const Eigen::Vector3d hit = origin + T_map_optical.linear() * (ray_opt * gt_depth);
                  const int prim = truth.surface_primitive(hit, 1e-3);
                  if (prim >= 0) {
                    const int m = world.static_primitives()[prim].material;
                    const sim::Material& mat = world.materials().at(m);
                    tv.textureless_background = textureless(mat);
                  }
                }
              }
            }
          }
        }
        if (frame_hits.count(it->first)) tv.rehit = true;
        if (!map_occupied(tree, unpack(it->first))) {
          finish_voxel(tv, true);
          it = tracked.erase(it);
        } else {
          ++it;
        }
      }
    }
    result.truth_s += seconds_since(t0);
    if (progress) progress(f + 1, frames);
  }
  for (const auto& kv : tracked)
    if (!kv.second.person_present && kv.second.clear_view_updates > 0) finish_voxel(kv.second, false);
  cs.person_voxels = ever_person.size();
  result.duration_s = duration;

  // Final scores.
  auto t0 = Clock::now();
  const octomap::OcTree& tree = mapper.tree();
  NearStatic near_static(truth, tree);
  std::unordered_set<uint64_t> occupied;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!tree.isNodeOccupied(*it)) continue;
    const OcTreeKey base = it.getIndexKey();  // smallest key of the node's cube
    const unsigned side = 1u << (tree.getTreeDepth() - it.getDepth());
    for (unsigned z = 0; z < side; ++z)
      for (unsigned y = 0; y < side; ++y)
        for (unsigned x = 0; x < side; ++x)
          occupied.insert(pack(OcTreeKey(static_cast<uint16_t>(base[0] + x), static_cast<uint16_t>(base[1] + y),
                                         static_cast<uint16_t>(base[2] + z))));
  }
  result.map_occupied = occupied.size();
  for (uint64_t c : occupied)
    if (near_static(unpack(c))) ++result.true_positive;
  auto occupied_near = [&](const OcTreeKey& k) {
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          if (occupied.count(pack(OcTreeKey(static_cast<uint16_t>(k[0] + dx), static_cast<uint16_t>(k[1] + dy),
                                            static_cast<uint16_t>(k[2] + dz)))))
            return true;
    return false;
  };
  result.gt_surface_voxels = seen_surface.size();
  for (uint64_t c : seen_surface) {
    const bool hit = occupied_near(unpack(c));
    if (hit) ++result.recalled;
    // Nearest static surface within the voxel's half-diagonal: a uniform material gives stereo
    // nothing to match, so these are reported apart.
    const octomap::point3d p = tree.keyToCoord(unpack(c));
    const int prim = truth.surface_primitive(Eigen::Vector3d(p.x(), p.y(), p.z()), 0.87 * res);
    if (prim >= 0 && textureless(world.materials().at(world.static_primitives()[prim].material))) {
      ++result.gt_textureless_voxels;
      if (hit) ++result.recalled_textureless;
    }
  }
  const size_t textured = result.gt_surface_voxels - result.gt_textureless_voxels;
  result.recall_textured = textured ? double(result.recalled - result.recalled_textureless) / textured : 0.0;
  result.precision = result.map_occupied ? double(result.true_positive) / result.map_occupied : 0.0;
  result.recall = result.gt_surface_voxels ? double(result.recalled) / result.gt_surface_voxels : 0.0;
  result.truth_s += seconds_since(t0);
  result.map = std::make_shared<octomap::OcTree>(tree);
  return result;
}

}  // namespace kestrel::octomap_mapper
