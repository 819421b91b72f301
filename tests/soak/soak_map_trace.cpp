// soak_map_trace: why is a close flown position open in the planner's grid of the soak replay?
//
//   build/bin/soak_map_trace [flight.csv] [--set '{mapper_key: value, ...}'] [--hold S] [--compare-holds S,S,...]
//
// --hold replaces the planner's obstacle hold (GridOptions::obstacle_hold_s; 0 = the grid as the
// map stands); --compare-holds also counts the open positions of pass 1 for each listed hold
// (extra planners fed the same map deltas, so one replay compares them).
// Pass 1 replays the flight (SoakReplay, the soak's settings) and lists the flown positions closer
// than the pass limit to a true obstacle that are open (not blocked) in the planner's grid. Pass 2
// replays it again (deterministic: the same frames and map) and follows every true-obstacle voxel
// that could block those positions (its planning cell within the safety radius of theirs): per
// frame, true-depth pixels and stereo points inside it, its hit count and log-odds before and after,
// and for every frame that lowered it the rays crossing it (measured rays ending behind it vs
// no-return free rays). Per open position it prints why those voxels do not block it: never seen
// (no true pixel within range), seen but never matched by stereo, hit then cleared (by which rays),
// or still unknown. A diagnostic tool, not a test: it asserts nothing.
#include <octomap/OcTree.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "kestrel/common/error.h"
#include "kestrel/octomap_mapper/fast_integrator.h"
#include "soak_replay.h"

namespace kestrel::test {
namespace {

struct OpenPosition {
  size_t frame;
  double t_s;
  Eigen::Vector3d p;
  double clearance;
};

// One true-obstacle voxel followed through the replay.
struct Voxel {
  octomap::OcTreeKey key;
  Eigen::Vector3d centre;
  std::string object;
  size_t frames_true_visible = 0;   // frames with a true-depth pixel in it within max range
  size_t frames_stereo_point = 0;   // frames with a stereo point in it
  size_t hit_updates = 0;           // frames its hit count rose
  size_t lowered_updates = 0;       // frames its log-odds fell
  size_t boosted_updates = 0;       // ... by more than the plain miss (dynamic clearing)
  size_t lowered_by_point_rays = 0; // measured rays ending behind it, summed over lowering frames
  size_t lowered_by_free_rays = 0;  // no-return rays, summed over lowering frames
  double first_true_visible_t = -1, first_hit_t = -1, last_hit_t = -1;
  std::string events;               // H = hit, m = miss, B = boosted miss, per changing frame
};

bool segment_hits_box(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& lo,
                      const Eigen::Vector3d& hi) {
  double t0 = 0.0, t1 = 1.0;
  const Eigen::Vector3d d = b - a;
  for (int k = 0; k < 3; ++k) {
    if (std::fabs(d[k]) < 1e-12) {
      if (a[k] < lo[k] || a[k] > hi[k]) return false;
      continue;
    }
    double ta = (lo[k] - a[k]) / d[k], tb = (hi[k] - a[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

float log_odds_or_nan(const octomap::OcTree& tree, const octomap::OcTreeKey& key) {
  const octomap::OcTreeNode* n = tree.search(key);
  return n ? n->getLogOdds() : NAN;
}

int run(int argc, char** argv) {
  std::string flight_path = kSoakFlight, overrides;
  double hold = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> compare_holds;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "--set" && i + 1 < argc) {
        overrides = argv[++i];
      } else if (a == "--hold" && i + 1 < argc) {
        hold = std::stod(argv[++i]);
      } else if (a == "--compare-holds" && i + 1 < argc) {
        std::stringstream list(argv[++i]);
        for (std::string item; std::getline(list, item, ',');) compare_holds.push_back(std::stod(item));
      } else if (!a.empty() && a[0] != '-') {
        flight_path = a;
      } else {
        throw std::invalid_argument(a);
      }
    }
  } catch (const std::exception&) {
    std::cerr << "usage: soak_map_trace [flight.csv] [--set '{mapper_key: value}'] [--hold S] "
                 "[--compare-holds S,S,...]\n";
    return 2;
  }
  const std::vector<FlightSample> flight = read_flight(flight_path);

  // Pass 1: the open positions (and, per compared hold, how many).
  std::vector<OpenPosition> open;
  size_t close = 0;
  {
    SoakReplay replay(kSoakLaunch, kSoakMission, overrides, hold);
    std::vector<std::unique_ptr<planning::Planner>> others;
    std::vector<size_t> others_open(compare_holds.size(), 0);
    for (double h : compare_holds) {
      planning::PlannerOptions po = replay.planner().options();
      po.grid.obstacle_hold_s = h;
      others.push_back(std::make_unique<planning::Planner>(po));
    }
    for (size_t i = 0; i < flight.size(); ++i) {
      const ReplayFrame f = replay.step(flight[i]);
      if (!others.empty()) {
        const std::vector<planning::CellChange> changes = cell_changes(f.inserted.delta);
        for (auto& planner : others) planner->apply_changes(changes, flight[i].t_s);
      }
      const Eigen::Vector3d p = flight[i].T_map_body.translation();
      const double c = obstacle_clearance(replay.world(), p);
      if (c >= replay.pass_limit_m()) continue;
      ++close;
      if (!replay.blocked(p)) open.push_back({i, flight[i].t_s, p, c});
      for (size_t k = 0; k < others.size(); ++k) {
        const planning::PlanningGrid& g = others[k]->grid();
        const planning::Index3 cell = g.cell_of(p);
        others_open[k] += !(g.contains(cell) && g.blocked(g.id(cell)));
      }
    }
    for (size_t k = 0; k < others.size(); ++k)
      std::printf("obstacle hold %.2f s: %zu of %zu close positions open\n", compare_holds[k], others_open[k], close);
    std::printf("obstacle hold %.2f s (traced): ", replay.planner().options().grid.obstacle_hold_s);
  }
  std::printf("%s: %zu frames, %zu close positions, %zu open\n", flight_path.c_str(), flight.size(), close,
              open.size());
  if (open.empty()) return 0;

  // The voxels that could block an open position: true obstacle inside the voxel (signed distance
  // of the centre within half the voxel diagonal) and its planning cell within the safety radius.
  SoakReplay replay(kSoakLaunch, kSoakMission, overrides, hold);
  const octomap::OcTree& tree0 = replay.mapper().tree();
  const double res = tree0.getResolution();
  const double plan_res = replay.planner().grid().options().resolution;
  const double radius = replay.planner().grid().options().safety_radius;
  const double max_range = replay.mapper().options().max_range;
  const sim::World& world = replay.world();
  auto plan_centre = [&](const Eigen::Vector3d& x) {
    return Eigen::Vector3d((std::floor(x.x() / plan_res) + 0.5) * plan_res, (std::floor(x.y() / plan_res) + 0.5) * plan_res,
                           (std::floor(x.z() / plan_res) + 0.5) * plan_res);
  };
  std::vector<Voxel> voxels;
  std::unordered_map<uint64_t, size_t> index;
  for (const OpenPosition& o : open) {
    const Eigen::Vector3d pc = plan_centre(o.p);
    const double reach = radius + plan_res;
    const octomap::OcTreeKey lo_key =
        tree0.coordToKey(octomap::point3d(pc.x() - reach, pc.y() - reach, pc.z() - reach));
    const octomap::OcTreeKey hi_key =
        tree0.coordToKey(octomap::point3d(pc.x() + reach, pc.y() + reach, pc.z() + reach));
    for (unsigned x = lo_key[0]; x <= hi_key[0]; ++x)
      for (unsigned y = lo_key[1]; y <= hi_key[1]; ++y)
        for (unsigned z = lo_key[2]; z <= hi_key[2]; ++z) {
          const octomap::OcTreeKey k(x, y, z);
          const uint64_t m = octomap_mapper::morton_code(k);
          if (index.count(m)) continue;
          const octomap::point3d c = tree0.keyToCoord(k);
          const Eigen::Vector3d centre(c.x(), c.y(), c.z());
          if ((plan_centre(centre) - pc).norm() > radius + 1e-9) continue;
          int best = -1;
          double best_d = INFINITY;
          const auto& prims = world.static_primitives();
          for (size_t j = 0; j < prims.size(); ++j) {
            const double d = sim::signed_distance(prims[j], centre);
            if (d < best_d) best_d = d, best = static_cast<int>(j);
          }
          if (best_d > 0.5 * std::sqrt(3.0) * res) continue;
          const int obj = prims[best].object;
          index[m] = voxels.size();
          voxels.push_back({k, centre, obj >= 0 ? world.objects()[obj].name : "?"});
        }
  }
  std::printf("%zu true-obstacle voxels could block them\n", voxels.size());

  // Pass 2: follow them.
  const StereoCalibration& cal = replay.calibration();
  const double plain_miss = std::log(replay.mapper().options().prob_miss / (1 - replay.mapper().options().prob_miss));
  size_t next_open = 0;
  for (size_t i = 0; i < flight.size() && next_open < open.size(); ++i) {
    const octomap::OcTree& before_tree = replay.mapper().tree();
    std::vector<float> lo_before(voxels.size());
    std::vector<unsigned> hits_before(voxels.size());
    for (size_t v = 0; v < voxels.size(); ++v) {
      lo_before[v] = log_odds_or_nan(before_tree, voxels[v].key);
      hits_before[v] = replay.mapper().hit_history().count(octomap_mapper::morton_code(voxels[v].key));
    }
    const ReplayFrame f = replay.step(flight[i]);
    const double t = flight[i].t_s;
    const Eigen::Isometry3d& T = f.T_map_optical;
    const Eigen::Vector3d origin = T.translation();
    const octomap::OcTree& tree = replay.mapper().tree();
    auto voxel_of = [&](const Eigen::Vector3d& x) -> long {
      octomap::OcTreeKey k;
      if (!tree.coordToKeyChecked(octomap::point3d(x.x(), x.y(), x.z()), k)) return -1;
      auto it = index.find(octomap_mapper::morton_code(k));
      return it == index.end() ? -1 : static_cast<long>(it->second);
    };
    std::vector<char> true_seen(voxels.size(), 0), stereo_seen(voxels.size(), 0);
    for (int r = 0; r < f.frame.depth.rows; ++r)
      for (int c = 0; c < f.frame.depth.cols; ++c) {
        const float z = f.frame.depth.at<float>(r, c);
        if (!std::isfinite(z) || z <= 0) continue;
        const Eigen::Vector3d q((c - cal.cx) / cal.fx * z, (r - cal.cy) / cal.fy * z, z);
        if (q.norm() > max_range) continue;
        const long v = voxel_of(T * q);
        if (v >= 0) true_seen[v] = 1;
      }
    std::vector<Eigen::Vector3d> point_ends, free_ends;
    for (const Eigen::Vector3f& q : f.points_camera) {
      const Eigen::Vector3d pm = T * q.cast<double>();
      point_ends.push_back(pm);
      const long v = voxel_of(pm);
      if (v >= 0) stereo_seen[v] = 1;
    }
    for (const Eigen::Vector3f& q : f.free_rays_camera) {
      const double n = q.cast<double>().norm();
      if (!(n > 0)) continue;
      free_ends.push_back(T * (q.cast<double>() * (std::min(n, max_range) / n)));
    }
    for (size_t v = 0; v < voxels.size(); ++v) {
      Voxel& vx = voxels[v];
      if (true_seen[v]) {
        if (vx.frames_true_visible++ == 0) vx.first_true_visible_t = t;
      }
      if (stereo_seen[v]) ++vx.frames_stereo_point;
      const unsigned hits = replay.mapper().hit_history().count(octomap_mapper::morton_code(vx.key));
      const float lo = log_odds_or_nan(tree, vx.key);
      if (hits > hits_before[v]) {
        ++vx.hit_updates;
        if (vx.first_hit_t < 0) vx.first_hit_t = t;
        vx.last_hit_t = t;
        vx.events += 'H';
      } else if (std::isfinite(lo) && (!std::isfinite(lo_before[v]) || lo < lo_before[v])) {
        const bool boosted = std::isfinite(lo_before[v]) && lo - lo_before[v] < plain_miss - 1e-3;
        ++vx.lowered_updates;
        vx.boosted_updates += boosted;
        if (vx.hit_updates > 0) vx.events += boosted ? 'B' : 'm';
        // Which rays crossed it (slab test; the DDA may differ at the voxel's boundary).
        const Eigen::Vector3d h = Eigen::Vector3d::Constant(0.5 * res);
        const Eigen::Vector3d bl = vx.centre - h, bh = vx.centre + h;
        for (const Eigen::Vector3d& e : point_ends) {
          const double n = (e - origin).norm();
          const Eigen::Vector3d end = n > max_range ? origin + (e - origin) * (max_range / n) : e;
          vx.lowered_by_point_rays += segment_hits_box(origin, end, bl, bh);
        }
        for (const Eigen::Vector3d& e : free_ends) vx.lowered_by_free_rays += segment_hits_box(origin, e, bl, bh);
      }
    }
    // Report every open position reached at this frame.
    for (; next_open < open.size() && open[next_open].frame == i; ++next_open) {
      const OpenPosition& o = open[next_open];
      const Eigen::Vector3d pc = plan_centre(o.p);
      size_t n = 0, unknown = 0, never_visible = 0, visible_no_stereo = 0, stereo_no_hit = 0, hit_cleared = 0,
             occupied = 0, by_points = 0, by_free = 0;
      double d_hit_cleared = INFINITY, d_nearest = INFINITY;
      std::vector<std::pair<double, size_t>> nearest;
      for (size_t v = 0; v < voxels.size(); ++v) {
        const Voxel& vx = voxels[v];
        if ((plan_centre(vx.centre) - pc).norm() > radius + 1e-9) continue;
        ++n;
        const double d = (vx.centre - o.p).norm();
        d_nearest = std::min(d_nearest, d);
        nearest.push_back({d, v});
        const float lo = log_odds_or_nan(tree, vx.key);
        if (std::isfinite(lo) && lo > tree.getOccupancyThresLog()) ++occupied;
        else if (vx.hit_updates > 0) {
          ++hit_cleared;
          d_hit_cleared = std::min(d_hit_cleared, d);
          by_points += vx.lowered_by_point_rays;
          by_free += vx.lowered_by_free_rays;
        } else if (vx.frames_stereo_point > 0) ++stereo_no_hit;
        else if (vx.frames_true_visible > 0) ++visible_no_stereo;
        else if (!std::isfinite(lo)) ++never_visible, ++unknown;
        else ++never_visible;
      }
      std::printf("open t %.1f s (%.2f, %.2f, %.2f) %.2f m: %zu voxels within reach (nearest %.2f m): occupied %zu, "
                  "hit then cleared %zu (nearest %.2f m; lowering rays: %zu measured, %zu free), stereo point but "
                  "no hit %zu, true-visible but no stereo point %zu, never true-visible %zu (%zu unknown)\n",
                  o.t_s, o.p.x(), o.p.y(), o.p.z(), o.clearance, n, d_nearest, occupied, hit_cleared, d_hit_cleared,
                  by_points, by_free, stereo_no_hit, visible_no_stereo, never_visible, unknown);
      std::sort(nearest.begin(), nearest.end());
      for (size_t k = 0; k < std::min<size_t>(8, nearest.size()); ++k) {
        const Voxel& vx = voxels[nearest[k].second];
        const float lo = log_odds_or_nan(tree, vx.key);
        std::printf("   %.2f m %s (%.2f, %.2f, %.2f) lo %6.2f hits %zu (first %.1f last %.1f s) seen %zu (first %.1f s) "
                    "stereo %zu lowered %zu (boosted %zu; rays %zu measured %zu free) %s\n",
                    nearest[k].first, vx.object.c_str(), vx.centre.x(), vx.centre.y(), vx.centre.z(), lo,
                    vx.hit_updates, vx.first_hit_t, vx.last_hit_t, vx.frames_true_visible, vx.first_true_visible_t,
                    vx.frames_stereo_point, vx.lowered_updates, vx.boosted_updates, vx.lowered_by_point_rays,
                    vx.lowered_by_free_rays, vx.events.substr(vx.events.size() > 60 ? vx.events.size() - 60 : 0).c_str());
      }
    }
  }
  return 0;
}

}  // namespace
}  // namespace kestrel::test

int main(int argc, char** argv) {
  try {
    return kestrel::test::run(argc, argv);
  } catch (const kestrel::InputError& e) {
    std::cerr << "soak_map_trace: " << e.what() << "\n";
    return 3;
  }
}
