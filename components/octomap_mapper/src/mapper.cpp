#include "kestrel/octomap_mapper/mapper.h"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/common/parameters.h"
#include "kestrel/octomap_mapper/map_io.h"

namespace kestrel::octomap_mapper {
namespace {

bool pose_finite(const Eigen::Isometry3d& T) { return T.matrix().allFinite(); }

bool file_exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0;
}

IntegratorOptions integrator_options(const MapperOptions& o) {
  IntegratorOptions io;
  io.max_range = o.max_range;
  io.threads = o.threads;
  io.dynamic_clear_log_odds = static_cast<float>(o.dynamic_clear_log_odds);
  io.dynamic_clear_core_radius = o.dynamic_clear_core_radius;
  io.dynamic_clear_max_hits = o.dynamic_clear_max_hits;
  io.dynamic_clear_floor_hits = o.dynamic_clear_floor_hits;
  io.dynamic_clear_confident_hits = o.dynamic_clear_confident_hits;
  return io;
}

void validate(const MapperOptions& o) {
  auto bad = [](const std::string& field, const std::string& msg) { throw InputError("MapperOptions", field, msg); };
  if (!(o.resolution > 0.0) || !std::isfinite(o.resolution)) bad("resolution", "must be > 0");
  if (!std::isfinite(o.max_range)) bad("max_range", "must be finite (< 0 = unlimited)");
  if (!(o.prob_hit > 0.5 && o.prob_hit < 1.0)) bad("prob_hit", "must be in (0.5, 1)");
  if (!(o.prob_miss > 0.0 && o.prob_miss < 0.5)) bad("prob_miss", "must be in (0, 0.5)");
  if (!(o.clamping_min > 0.0 && o.clamping_min < o.clamping_max && o.clamping_max < 1.0))
    bad("clamping_min", "need 0 < clamping_min < clamping_max < 1");
  if (!(o.occupancy_threshold > 0.0 && o.occupancy_threshold < 1.0)) bad("occupancy_threshold", "must be in (0, 1)");
  if (!(o.dynamic_clear_log_odds <= 0.0)) bad("dynamic_clear_log_odds", "must be <= 0");
  if (!(o.dynamic_clear_core_radius >= 0.0 && o.dynamic_clear_core_radius <= 1.0))
    bad("dynamic_clear_core_radius", "must be in [0, 1] voxel edges");
  if (o.dynamic_clear_max_hits < 0 || o.dynamic_clear_max_hits > 255)
    bad("dynamic_clear_max_hits", "must be in [0, 255] updates");
  if (o.dynamic_clear_floor_hits < 1 || o.dynamic_clear_floor_hits > 255)
    bad("dynamic_clear_floor_hits", "must be in [1, 255] updates");
  if (o.dynamic_clear_confident_hits < 0 || o.dynamic_clear_confident_hits > 255)
    bad("dynamic_clear_confident_hits", "must be in [0, 255] updates");
  if (o.threads < 1) bad("threads", "must be >= 1");
  if (!(o.rebuild_min_shift_voxels >= 0.0) || !std::isfinite(o.rebuild_min_shift_voxels))
    bad("rebuild_min_shift_voxels", "must be finite and >= 0");
  if (!(o.autosave_period_s > 0.0)) bad("autosave_period_s", "must be > 0");
}

}  // namespace

MapperOptions MapperOptions::from_parameters(const Parameters& p) {
  MapperOptions o;
  o.resolution = p.get_double("resolution", o.resolution, 0.001, 10.0);
  o.max_range = p.get_double("max_range", o.max_range);
  o.prob_hit = p.get_double("prob_hit", o.prob_hit, 0.5, 1.0);
  o.prob_miss = p.get_double("prob_miss", o.prob_miss, 0.0, 0.5);
  o.clamping_min = p.get_double("clamping_min", o.clamping_min, 0.0, 1.0);
  o.clamping_max = p.get_double("clamping_max", o.clamping_max, 0.0, 1.0);
  o.occupancy_threshold = p.get_double("occupancy_threshold", o.occupancy_threshold, 0.0, 1.0);
  o.dynamic_clear_log_odds = p.get_double("dynamic_clear_log_odds", o.dynamic_clear_log_odds, -100.0, 0.0);
  o.dynamic_clear_core_radius =
      p.get_double("dynamic_clear_core_radius", o.dynamic_clear_core_radius, 0.0, 1.0);
  o.dynamic_clear_max_hits =
      static_cast<int>(p.get_int("dynamic_clear_max_hits", o.dynamic_clear_max_hits, 0, 255));
  o.dynamic_clear_floor_hits =
      static_cast<int>(p.get_int("dynamic_clear_floor_hits", o.dynamic_clear_floor_hits, 1, 255));
  o.dynamic_clear_confident_hits =
      static_cast<int>(p.get_int("dynamic_clear_confident_hits", o.dynamic_clear_confident_hits, 0, 255));
  o.ground_filter = p.get_bool("ground_filter", o.ground_filter);
  o.ground_z = p.get_double("ground_z", o.ground_z);
  o.threads = static_cast<int>(p.get_int("threads", o.threads, 1, 64));
  o.keep_keyframes = p.get_bool("keep_keyframes", o.keep_keyframes);
  o.rebuild_min_shift_voxels = p.get_double("rebuild_min_shift_voxels", o.rebuild_min_shift_voxels, 0.0, 1000.0);
  o.autosave_path = p.get_string("autosave_path", o.autosave_path);
  o.autosave_period_s = p.get_double("autosave_period_s", o.autosave_period_s, 0.001);
  o.load_path = p.get_string("load_path", o.load_path);
  return o;
}

Mapper::Mapper(MapperOptions options)
    : options_((validate(options), options)),
      integrator_(integrator_options(options_)),
      history_(std::make_unique<HitHistory>()) {
  if (!options_.load_path.empty() && file_exists(options_.load_path)) {
    tree_ = load_map(options_.load_path);
    if (std::fabs(tree_->getResolution() - options_.resolution) > 1e-9)
      throw InputError(options_.load_path, "res",
                       "map resolution " + std::to_string(tree_->getResolution()) + " differs from the configured " +
                           std::to_string(options_.resolution));
    configure_tree(*tree_);
    seed_hit_history(*tree_, history_.get());
    KLOG_INFO("mapper", "continuing map " << options_.load_path << " (" << tree_->getNumLeafNodes() << " leaves)");
  } else {
    tree_ = make_tree();
  }
  last_autosave_ = std::chrono::steady_clock::now();
}

Mapper::~Mapper() {
  if (rebuild_thread_.joinable()) rebuild_thread_.join();
}

void Mapper::configure_tree(octomap::OcTree& tree) const {
  tree.setProbHit(options_.prob_hit);
  tree.setProbMiss(options_.prob_miss);
  tree.setClampingThresMin(options_.clamping_min);
  tree.setClampingThresMax(options_.clamping_max);
  tree.setOccupancyThres(options_.occupancy_threshold);
}

std::unique_ptr<octomap::OcTree> Mapper::make_tree() const {
  auto tree = std::make_unique<octomap::OcTree>(options_.resolution);
  configure_tree(*tree);
  return tree;
}

IntegrationStats Mapper::integrate(octomap::OcTree& tree, HitHistory* history, const Keyframe& frame,
                                  std::vector<LeafRecord>* changed) {
  const Eigen::Isometry3d& T = frame.T_map_camera;
  std::vector<octomap::point3d> points;
  std::vector<octomap::point3d> free_ends;
  points.reserve(frame.points.size());
  // A free ray reaching max range is extended beyond it so that the integrator cuts it exactly like
  // OctoMap cuts a too-far endpoint (bit-identical to insertPointCloud); a shorter one (a no-return
  // pixel bounded by its neighbours' depth) keeps its end. 1e-4 relative absorbs the float rounding
  // of ends placed exactly at the stereo range.
  const double max_range = options_.max_range;
  const double full_length = 2.0 * max_range + 1.0;
  auto to_map = [&](const Eigen::Vector3d& p_camera) {
    const Eigen::Vector3d p = T * p_camera;
    return octomap::point3d(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  };
  auto add_free = [&](const Eigen::Vector3f& end) {
    if (!end.allFinite()) return;
    const float n = end.norm();  // float, as the tests' OctoMap reference computes it
    if (!(n > 0.0f)) return;
    if (max_range > 0.0 && n >= max_range * (1.0 - 1e-4))
      free_ends.push_back(to_map(end.cast<double>() / n * full_length));
    else
      free_ends.push_back(to_map(end.cast<double>()));
  };
  for (const Eigen::Vector3f& p : frame.points) {
    if (!p.allFinite()) continue;  // no usable direction for a NaN point
    const octomap::point3d pm = to_map(p.cast<double>());
    if (options_.ground_filter && pm.z() < options_.ground_z) continue;
    points.push_back(pm);
  }
  for (const Eigen::Vector3f& d : frame.free_rays) add_free(d);
  const Eigen::Vector3d o = T.translation();
  const octomap::point3d origin(static_cast<float>(o.x()), static_cast<float>(o.y()), static_cast<float>(o.z()));
  return integrator_.insert(tree, points, origin, free_ends, changed, history);
}

InsertResult Mapper::insert(const std::vector<Eigen::Vector3f>& points_camera,
                            const std::vector<Eigen::Vector3f>& free_rays_camera, const Eigen::Isometry3d& T_map_camera,
                            int64_t node_id) {
  if (!pose_finite(T_map_camera)) throw InputError("T_map_camera", "pose", "non-finite transform");
  InsertResult result;
  if (auto swapped = poll_rebuild()) {
    result.rebuilt = true;
    (void)swapped;  // the caller sees `rebuilt`; this insert's delta carries requires_snapshot
  }
  Keyframe frame;
  frame.node_id = node_id;
  frame.points = points_camera;
  frame.free_rays = free_rays_camera;
  frame.T_map_camera = T_map_camera;
  frame.T_map_camera_mapped = T_map_camera;
  result.stats = integrate(*tree_, history_.get(), frame, &result.delta.records);
  ++sequence_;
  result.delta.sequence = sequence_;
  result.delta.resolution = tree_->getResolution();
  if (result.rebuilt) {
    // Replicas cannot follow a swap incrementally: mark the discontinuity, they fetch a snapshot.
    result.delta.requires_snapshot = true;
    result.delta.records.clear();
  }
  if (node_id >= 0 && options_.keep_keyframes) {
    keyframes_[node_id] = std::move(frame);
    if (rebuild_active_) inserted_during_rebuild_.push_back(node_id);
  }
  maybe_autosave();
  return result;
}

double Mapper::lever_arm(const Keyframe& frame) const {
  if (options_.max_range > 0.0) return options_.max_range;
  double r2 = 0.0;
  for (const auto* cloud : {&frame.points, &frame.free_rays})
    for (const Eigen::Vector3f& p : *cloud)
      if (p.allFinite()) r2 = std::max(r2, static_cast<double>(p.squaredNorm()));
  return std::sqrt(r2);
}

size_t Mapper::update_poses(const std::map<int64_t, Eigen::Isometry3d>& poses) {
  for (const auto& [id, T] : poses)
    if (!pose_finite(T)) throw InputError("update_poses", "node " + std::to_string(id), "non-finite transform");
  // A stored point p at range |p| moves by at most |dt| + angle * |p| between two poses.
  const double min_shift = options_.rebuild_min_shift_voxels * options_.resolution;
  size_t moved = 0;
  for (const auto& [id, T] : poses) {
    auto it = keyframes_.find(id);
    if (it == keyframes_.end()) continue;
    Keyframe& kf = it->second;
    kf.T_map_camera = T;
    const Eigen::Isometry3d& M = kf.T_map_camera_mapped;
    const double dt = (T.translation() - M.translation()).norm();
    const double angle = Eigen::AngleAxisd(M.linear().transpose() * T.linear()).angle();
    if (dt + angle * lever_arm(kf) > min_shift) ++moved;
  }
  if (moved == 0) return 0;
  for (auto& kv : keyframes_) kv.second.T_map_camera_mapped = kv.second.T_map_camera;
  if (rebuild_thread_.joinable()) rebuild_thread_.join();  // a newer correction supersedes it
  rebuilt_tree_.reset();
  rebuilt_history_.reset();
  rebuild_done_ = false;
  rebuild_active_ = true;
  inserted_during_rebuild_.clear();
  // The worker gets its own copy of the store, so insert() may keep adding keyframes meanwhile.
  auto frames = std::make_shared<std::vector<Keyframe>>();
  frames->reserve(keyframes_.size());
  for (const auto& kv : keyframes_) frames->push_back(kv.second);
  rebuild_thread_ = std::thread([this, frames]() {
    auto tree = make_tree();
    auto history = std::make_unique<HitHistory>(history_->max_voxels());
    for (const Keyframe& f : *frames) integrate(*tree, history.get(), f, nullptr);
    rebuilt_tree_ = std::move(tree);
    rebuilt_history_ = std::move(history);
    rebuild_done_ = true;
  });
  return moved;
}

bool Mapper::rebuild_running() const { return rebuild_active_ && !rebuild_done_; }

std::optional<OctreeDelta> Mapper::poll_rebuild() {
  if (!rebuild_active_ || !rebuild_done_) return std::nullopt;
  if (rebuild_thread_.joinable()) rebuild_thread_.join();
  rebuild_active_ = false;
  for (int64_t id : inserted_during_rebuild_) {
    auto it = keyframes_.find(id);
    if (it != keyframes_.end()) integrate(*rebuilt_tree_, rebuilt_history_.get(), it->second, nullptr);
  }
  inserted_during_rebuild_.clear();
  tree_ = std::move(rebuilt_tree_);
  history_ = std::move(rebuilt_history_);
  KLOG_INFO("mapper", "re-integrated " << keyframes_.size() << " keyframes after a pose update");
  return discontinuity();
}

std::optional<OctreeDelta> Mapper::wait_for_rebuild() {
  if (!rebuild_active_) return std::nullopt;
  if (rebuild_thread_.joinable()) rebuild_thread_.join();
  return poll_rebuild();
}

OctreeDelta Mapper::discontinuity() {
  OctreeDelta d;
  d.sequence = ++sequence_;
  d.resolution = tree_->getResolution();
  d.requires_snapshot = true;
  return d;
}

OctreeDelta Mapper::clear() {
  if (rebuild_thread_.joinable()) rebuild_thread_.join();
  rebuild_active_ = false;
  rebuilt_tree_.reset();
  rebuilt_history_.reset();
  keyframes_.clear();
  tree_ = make_tree();
  history_->clear();
  return discontinuity();
}

void Mapper::save(const std::string& path) const { save_map(*tree_, path); }

bool Mapper::maybe_autosave(std::chrono::steady_clock::time_point now) {
  if (options_.autosave_path.empty()) return false;
  if (std::chrono::duration<double>(now - last_autosave_).count() < options_.autosave_period_s) return false;
  save(options_.autosave_path);
  last_autosave_ = now;
  return true;
}

}  // namespace kestrel::octomap_mapper
