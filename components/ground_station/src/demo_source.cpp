// Synthetic world + discovery + grid planner for the ground-station demo mode.
#include "kestrel/ground_station/demo_source.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <queue>
#include <random>
#include <unordered_set>

#include "kestrel/ground_station/voxel_frame.h"

namespace kestrel::ground {

namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
double ground_height(double x, double y) { return 0.35 * std::sin(x / 5.0) * std::cos(y / 6.5) + 0.1 * std::sin(0.7 * x + 0.3 * y); }
}  // namespace

DemoSource::DemoSource(DemoOptions options) : opt_(options) {
  n_ = static_cast<int>(std::lround(opt_.world_size_m / opt_.voxel_size_m));
  build_world();
  position_ = {-opt_.world_size_m * 0.4, -opt_.world_size_m * 0.4, opt_.flight_altitude_m};
  goal_ = {opt_.world_size_m * 0.4, opt_.world_size_m * 0.4, opt_.flight_altitude_m};
}

int DemoSource::cell(double v) const {
  return std::clamp(static_cast<int>(std::floor((v + opt_.world_size_m / 2) / opt_.voxel_size_m)), 0, n_ - 1);
}
double DemoSource::centre(int i) const { return (i + 0.5) * opt_.voxel_size_m - opt_.world_size_m / 2; }

void DemoSource::build_world() {
  const double s = opt_.voxel_size_m;
  buckets_.assign(static_cast<size_t>(n_) * n_, {});
  std::unordered_set<uint64_t> keys;
  auto add = [&](int ix, int iy, double z) {
    const std::array<float, 3> v{static_cast<float>(centre(ix)), static_cast<float>(centre(iy)),
                                 static_cast<float>((std::floor(z / s) + 0.5) * s)};
    if (!keys.insert(voxel_key(v, s)).second) return;  // a pillar's foot can share the ground voxel
    buckets_[static_cast<size_t>(iy) * n_ + ix].push_back(static_cast<uint32_t>(world_.size()));
    world_.push_back(v);
  };
  // Ground surface: the top voxel of each column.
  for (int iy = 0; iy < n_; ++iy)
    for (int ix = 0; ix < n_; ++ix) add(ix, iy, ground_height(centre(ix), centre(iy)) - 0.5 * s);
  // Pillars and walls (seeded), kept away from the start corner.
  std::mt19937 rng(opt_.seed);
  std::uniform_real_distribution<double> pos(-opt_.world_size_m * 0.42, opt_.world_size_m * 0.42);
  const double start = -opt_.world_size_m * 0.4;
  auto column = [&](int ix, int iy, double top) {
    for (double z = ground_height(centre(ix), centre(iy)) + 0.5 * s; z < top; z += s) add(ix, iy, z);
  };
  for (int k = 0; k < 18; ++k) {
    const double cx = pos(rng), cy = pos(rng);
    if (std::hypot(cx - start, cy - start) < 4) continue;
    const double r = 0.5 + 0.8 * std::uniform_real_distribution<double>(0, 1)(rng);
    const double top = 2.5 + 3.5 * std::uniform_real_distribution<double>(0, 1)(rng);
    for (int iy = cell(cy - r); iy <= cell(cy + r); ++iy)
      for (int ix = cell(cx - r); ix <= cell(cx + r); ++ix)
        if (std::hypot(centre(ix) - cx, centre(iy) - cy) <= r) column(ix, iy, top);
  }
  for (int k = 0; k < 4; ++k) {
    const double cx = pos(rng), cy = pos(rng);
    if (std::hypot(cx - start, cy - start) < 6) continue;
    const bool along_x = k % 2 == 0;
    const double half = 4 + 4 * std::uniform_real_distribution<double>(0, 1)(rng);
    for (double u = -half; u <= half; u += s) {
      if (std::abs(u) < 1.0) continue;  // a door in the middle
      const double x = along_x ? cx + u : cx, y = along_x ? cy : cy + u;
      if (std::abs(x) < opt_.world_size_m / 2 && std::abs(y) < opt_.world_size_m / 2) column(cell(x), cell(y), 3.0);
    }
  }
  discovered_.assign(world_.size(), 0);
  blocked_.assign(static_cast<size_t>(n_) * n_, 0);
}

size_t DemoSource::discover(std::vector<std::array<float, 3>>* added) {
  const double r = opt_.sensing_radius_m;
  const int inflate = static_cast<int>(std::ceil(0.4 / opt_.voxel_size_m));
  for (int iy = cell(position_.y - r); iy <= cell(position_.y + r); ++iy)
    for (int ix = cell(position_.x - r); ix <= cell(position_.x + r); ++ix)
      for (uint32_t i : buckets_[static_cast<size_t>(iy) * n_ + ix]) {
        if (discovered_[i]) continue;
        const auto& v = world_[i];
        if (std::hypot(v[0] - position_.x, v[1] - position_.y, v[2] - position_.z) > r) continue;
        discovered_[i] = 1;
        ++discovered_count_;
        added->push_back(v);
        if (std::abs(v[2] - opt_.flight_altitude_m) < 1.0)
          for (int dy = -inflate; dy <= inflate; ++dy)
            for (int dx = -inflate; dx <= inflate; ++dx) {
              const int bx = ix + dx, by = iy + dy;
              if (bx >= 0 && by >= 0 && bx < n_ && by < n_) blocked_[static_cast<size_t>(by) * n_ + bx] = 1;
            }
      }
  return added->size();
}

bool DemoSource::blocked(int ix, int iy) const {
  return ix < 0 || iy < 0 || ix >= n_ || iy >= n_ || blocked_[static_cast<size_t>(iy) * n_ + ix];
}

bool DemoSource::line_of_sight(int x0, int y0, int x1, int y1) const {
  const int steps = std::max(std::abs(x1 - x0), std::abs(y1 - y0)) * 2 + 1;
  for (int k = 0; k <= steps; ++k) {
    const double a = static_cast<double>(k) / steps;
    if (blocked(static_cast<int>(std::lround(x0 + a * (x1 - x0))), static_cast<int>(std::lround(y0 + a * (y1 - y0)))))
      return false;
  }
  return true;
}

DemoSource::PlanResult DemoSource::plan(const Vec3& from, const Vec3& to) const {
  const auto t0 = Clock::now();
  PlanResult result;
  const int sx = cell(from.x), sy = cell(from.y), gx = cell(to.x), gy = cell(to.y);
  if (blocked(gx, gy)) {
    result.ms = ms_since(t0);
    return result;
  }
  // 8-connected A* with the octile heuristic; the start cell is allowed even if inflated.
  const size_t cells = static_cast<size_t>(n_) * n_;
  std::vector<float> g(cells, INFINITY);
  std::vector<int32_t> parent(cells, -1);
  using Item = std::pair<float, int32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  auto h = [&](int x, int y) {
    const int dx = std::abs(x - gx), dy = std::abs(y - gy);
    return static_cast<float>(std::max(dx, dy) + (std::sqrt(2.0) - 1) * std::min(dx, dy));
  };
  const int32_t start = sy * n_ + sx, goal = gy * n_ + gx;
  g[start] = 0;
  open.push({h(sx, sy), start});
  while (!open.empty()) {
    const auto [f, cur] = open.top();
    open.pop();
    if (cur == goal) break;
    const int cx = cur % n_, cy = cur / n_;
    if (f > g[cur] + h(cx, cy) + 1e-4f) continue;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if (!dx && !dy) continue;
        const int nx = cx + dx, ny = cy + dy;
        if (blocked(nx, ny) || (dx && dy && (blocked(cx + dx, cy) || blocked(cx, cy + dy)))) continue;
        const int32_t nb = ny * n_ + nx;
        const float cost = g[cur] + ((dx && dy) ? 1.41421356f : 1.0f);
        if (cost < g[nb]) {
          g[nb] = cost;
          parent[nb] = cur;
          open.push({cost + h(nx, ny), nb});
        }
      }
  }
  if (!std::isfinite(g[goal])) {
    result.ms = ms_since(t0);
    return result;
  }
  std::vector<int32_t> cells_path;
  for (int32_t c = goal; c != -1; c = parent[c]) cells_path.push_back(c);
  std::reverse(cells_path.begin(), cells_path.end());
  const double total = cells_path.size() > 1 ? cells_path.size() - 1.0 : 1.0;
  for (size_t i = 0; i < cells_path.size(); ++i) {
    const double a = i / total;
    result.raw.push_back({centre(cells_path[i] % n_), centre(cells_path[i] / n_), from.z + a * (to.z - from.z)});
  }
  result.raw.front() = from;
  result.raw.back() = to;
  // Line-of-sight shortcutting, then three rounds of Chaikin corner cutting.
  std::vector<Vec3> pulled{result.raw.front()};
  size_t anchor = 0;
  for (size_t i = 2; i < result.raw.size(); ++i) {
    const auto& a = result.raw[anchor];
    const auto& b = result.raw[i];
    if (!line_of_sight(cell(a.x), cell(a.y), cell(b.x), cell(b.y))) {
      pulled.push_back(result.raw[i - 1]);
      anchor = i - 1;
    }
  }
  pulled.push_back(result.raw.back());
  std::vector<Vec3> smooth = pulled;
  for (int round = 0; round < 3 && smooth.size() > 2; ++round) {
    std::vector<Vec3> next{smooth.front()};
    for (size_t i = 0; i + 1 < smooth.size(); ++i) {
      const Vec3& p = smooth[i];
      const Vec3& q = smooth[i + 1];
      next.push_back({0.75 * p.x + 0.25 * q.x, 0.75 * p.y + 0.25 * q.y, 0.75 * p.z + 0.25 * q.z});
      next.push_back({0.25 * p.x + 0.75 * q.x, 0.25 * p.y + 0.75 * q.y, 0.25 * p.z + 0.75 * q.z});
    }
    next.push_back(smooth.back());
    smooth = std::move(next);
  }
  result.smoothed = std::move(smooth);
  result.ok = true;
  result.ms = ms_since(t0);
  return result;
}

void DemoSource::set_goal(double x, double y, double z) {
  const double lim = opt_.world_size_m / 2 - opt_.voxel_size_m;
  std::lock_guard<std::mutex> lock(goal_mutex_);
  pending_goal_ = Vec3{std::clamp(x, -lim, lim), std::clamp(y, -lim, lim), std::clamp(z, 0.3, 6.0)};
}

void DemoSource::step(double dt, GroundServer& server) {
  t_ += dt;
  since_plan_ += dt;
  since_stats_ += dt;
  {
    std::lock_guard<std::mutex> lock(goal_mutex_);
    if (pending_goal_) {
      goal_ = *pending_goal_;
      pending_goal_.reset();
      user_goal_ = true;
      goal_changed_ = true;
    }
  }
  const auto t_map = Clock::now();
  std::vector<std::array<float, 3>> added;
  if (discover(&added) > 0) server.publish_voxel_delta(added, {}, opt_.voxel_size_m);
  last_map_ms_ = ms_since(t_map);

  if (goal_changed_ || since_plan_ >= opt_.replan_period_s) {
    if (goal_changed_) server.publish_goal(goal_);
    goal_changed_ = false;
    since_plan_ = 0;
    PlanResult p = plan(position_, goal_);
    ++replans_;
    last_plan_ms_ = p.ms;
    path_ok_ = p.ok;
    server.publish_path(p.raw, p.smoothed);
    route_ = p.smoothed;
    route_index_ = route_.size() > 1 ? 1 : 0;
    double length = 0;
    for (size_t i = 1; i < route_.size(); ++i)
      length += std::hypot(route_[i].x - route_[i - 1].x, route_[i].y - route_[i - 1].y, route_[i].z - route_[i - 1].z);
    server.publish_planner_status({{"state", p.ok ? "following" : "no_path"},
                                   {"goal", {goal_.x, goal_.y, goal_.z}},
                                   {"path_length_m", length},
                                   {"raw_points", p.raw.size()},
                                   {"smoothed_points", p.smoothed.size()},
                                   {"replans", replans_},
                                   {"plan_ms", p.ms}});
  }
  // Follow the smoothed route.
  double budget = opt_.speed_mps * dt;
  while (budget > 0 && route_index_ < route_.size()) {
    const Vec3& target = route_[route_index_];
    const double dx = target.x - position_.x, dy = target.y - position_.y, dz = target.z - position_.z;
    const double d = std::hypot(dx, dy, dz);
    if (d <= budget) {
      position_ = target;
      budget -= d;
      ++route_index_;
    } else {
      position_ = {position_.x + dx / d * budget, position_.y + dy / d * budget, position_.z + dz / d * budget};
      if (std::hypot(dx, dy) > 1e-6) yaw_ = std::atan2(dy, dx);
      budget = 0;
    }
  }
  if (!user_goal_ && std::hypot(goal_.x - position_.x, goal_.y - position_.y, goal_.z - position_.z) < 0.3) {
    // Reached a tour goal: fly on to the next corner of the world (a user goal is held instead).
    const double c = opt_.world_size_m * 0.4;
    const Vec3 corners[] = {{c, -c, 2.0}, {-c, c, 1.2}, {0, 0, 2.5}, {c, c, 1.5}, {-c, -c, 1.5}};
    goal_ = corners[demo_goal_index_++ % 5];
    goal_changed_ = true;
  }
  Pose pose;
  pose.t = t_;
  pose.position = position_;
  pose.orientation = {0, 0, std::sin(yaw_ / 2), std::cos(yaw_ / 2)};
  server.publish_pose(pose);

  if (since_stats_ >= 0.5) {
    since_stats_ = 0;
    const ServerState s = server.state();
    server.publish_stats(nlohmann::json::array({
        {{"name", "demo_mapper"}, {"rate_hz", 1.0 / dt}, {"latency_ms", last_map_ms_}, {"status", "ok"},
         {"detail", std::to_string(discovered_count_) + "/" + std::to_string(world_.size()) + " voxels"}},
        {{"name", "demo_planner"}, {"rate_hz", 1.0 / opt_.replan_period_s}, {"latency_ms", last_plan_ms_},
         {"status", path_ok_ ? "ok" : "warn"}, {"detail", path_ok_ ? "path found" : "no path"}},
        {{"name", "ground_server"}, {"rate_hz", 1.0 / dt}, {"latency_ms", 0.0}, {"status", "ok"},
         {"detail", std::to_string(s.clients) + " browser(s)"}},
    }));
  }
}

}  // namespace kestrel::ground
