// Kestrel's batched, deduplicated, multi-threaded point-cloud insertion (see fast_integrator.h).
//
// Exactness notes (why the result equals OcTree::insertPointCloud bit for bit):
//  * ray keys: the DDA below reproduces computeRayKeys' arithmetic (float direction/length,
//    double tMax/tDelta, the same tie-breaking between axes, the same two stop tests);
//  * the per-endpoint range test and max-range truncation use OctoMap's float Vector3 maths;
//  * each unique key is updated once per frame in both implementations; the value found at a key
//    before the frame decides OctoMap's early abort (updateNode returns when the node already sits
//    at the clamping bound), and pruning/expansion never change the value seen at a key, so the
//    order of updates does not matter for the leaves;
//  * every inner node on the path of a non-aborted update ends "pruned if collapsible, else
//    max-child occupancy", which is what updateNodeRecurs leaves after its last visit.
#include "kestrel/octomap_mapper/fast_integrator.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <thread>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif
#include <ctime>
#include <cstdio>
#include <cstdlib>

namespace kestrel::octomap_mapper {
namespace {

using octomap::OcTreeKey;
using octomap::OcTreeNode;
using octomap::point3d;

/// Legal access to OcTreeBaseImpl's protected root pointer and node counter (pointer-to-member
/// formed through a derived class), needed to create the root of an empty tree.
struct TreeAccess : octomap::OcTree {
  static auto root_member() { return &TreeAccess::root; }
  static auto size_member() { return &TreeAccess::tree_size; }
};

OcTreeNode* ensure_root(octomap::OcTree& tree, bool* created) {
  auto root_ptr = TreeAccess::root_member();
  OcTreeNode*& root = tree.*root_ptr;
  *created = false;
  if (root == nullptr) {
    root = new OcTreeNode();
    auto size_ptr = TreeAccess::size_member();
    (tree.*size_ptr)++;
    *created = true;
  }
  return root;
}

inline uint64_t spread_bits(uint64_t v) {
  // Spread the 16 low bits of v so that bit i lands at bit 3i.
  v &= 0xFFFF;
  v = (v | (v << 16)) & 0x0000FF0000FFull;
  v = (v | (v << 8)) & 0x00F00F00F00Full;
  v = (v | (v << 4)) & 0x0C30C30C30C3ull;
  v = (v | (v << 2)) & 0x249249249249ull;
  return v;
}

inline uint16_t compact_bits(uint64_t v) {
  v &= 0x249249249249ull;
  v = (v | (v >> 2)) & 0x0C30C30C30C3ull;
  v = (v | (v >> 4)) & 0x00F00F00F00Full;
  v = (v | (v >> 8)) & 0x0000FF0000FFull;
  v = (v | (v >> 16)) & 0xFFFF;
  return static_cast<uint16_t>(v);
}

inline OcTreeKey key_from_morton(uint64_t code) {
  return OcTreeKey(compact_bits(code), compact_bits(code >> 1), compact_bits(code >> 2));
}

/// Key of the centre of the node at `depth` containing `key` (OctoMap's iterator convention).
inline OcTreeKey node_key(const OcTreeKey& key, unsigned depth) {
  if (depth >= 16) return key;
  const unsigned low = 16 - depth;
  const uint16_t mask = static_cast<uint16_t>(0xFFFFu << low);
  const uint16_t centre = static_cast<uint16_t>(1u << (low - 1));
  return OcTreeKey(static_cast<uint16_t>((key[0] & mask) | centre),
                   static_cast<uint16_t>((key[1] & mask) | centre),
                   static_cast<uint16_t>((key[2] & mask) | centre));
}

inline unsigned child_index(uint64_t code, unsigned depth) {
  // The child of a node at `depth` is selected by key bit (15 - depth) of each axis.
  return static_cast<unsigned>((code >> (3 * (15 - depth))) & 7u);
}

/// Per-thread key accumulator: a dense bitmap over the frame's key box, with an overflow list
/// for keys outside it (cannot happen for the computed box, but keeps the code total).
struct KeyBox {
  int lo[3] = {0, 0, 0};
  int n[3] = {0, 0, 0};
  bool dense = false;
};

struct KeySink {
  const KeyBox* box = nullptr;
  std::vector<uint64_t> free_bits;
  std::vector<uint64_t> occ_bits;
  std::vector<uint64_t> free_overflow;  // Morton codes
  std::vector<uint64_t> occ_overflow;

  void reset(const KeyBox& b) {
    box = &b;
    const size_t cells = b.dense ? static_cast<size_t>(b.n[0]) * b.n[1] * b.n[2] : 0;
    free_bits.assign((cells + 63) / 64, 0);
    occ_bits.assign((cells + 63) / 64, 0);
    free_overflow.clear();
    occ_overflow.clear();
  }
  inline bool index_of(const OcTreeKey& k, size_t* idx) const {
    if (!box->dense) return false;
    const unsigned x = static_cast<unsigned>(k[0] - box->lo[0]);
    const unsigned y = static_cast<unsigned>(k[1] - box->lo[1]);
    const unsigned z = static_cast<unsigned>(k[2] - box->lo[2]);
    if (x >= static_cast<unsigned>(box->n[0]) || y >= static_cast<unsigned>(box->n[1]) ||
        z >= static_cast<unsigned>(box->n[2]))
      return false;
    *idx = (static_cast<size_t>(z) * box->n[1] + y) * box->n[0] + x;
    return true;
  }
  inline void add_free(const OcTreeKey& k) {
    size_t idx;
    if (index_of(k, &idx))
      free_bits[idx >> 6] |= (uint64_t{1} << (idx & 63));
    else
      free_overflow.push_back(morton_code(k));
  }
  inline void add_occupied(const OcTreeKey& k) {
    size_t idx;
    if (index_of(k, &idx))
      occ_bits[idx >> 6] |= (uint64_t{1} << (idx & 63));
    else
      occ_overflow.push_back(morton_code(k));
  }
};

/// One ray to trace: origin -> end; `occupied_end` marks the end voxel occupied.
struct Ray {
  point3d end;
  bool occupied_end = false;
};

/// The 3D DDA of computeRayKeys (Amanatides & Woo), marking every visited key except the end key.
/// Returns false when an end is outside the tree (OctoMap then skips the ray).
template <class Visit>
void visit_ray_keys(const octomap::OcTree& tree, const point3d& origin, const OcTreeKey& key_origin,
                    const point3d& end, Visit&& visit) {
  OcTreeKey key_end;
  if (!tree.coordToKeyChecked(end, key_end)) return;
  if (key_origin == key_end) return;
  visit(key_origin);

  point3d direction = end - origin;
  const float length = static_cast<float>(direction.norm());
  direction /= length;
  const double resolution = tree.getResolution();

  int step[3];
  double t_max[3];
  double t_delta[3];
  OcTreeKey current = key_origin;
  for (int i = 0; i < 3; ++i) {
    const float d = direction(i);
    step[i] = d > 0.0f ? 1 : (d < 0.0f ? -1 : 0);
    if (step[i] != 0) {
      double border = tree.keyToCoord(current[i]);
      border += static_cast<float>(step[i] * resolution * 0.5);
      t_max[i] = (border - origin(i)) / d;
      t_delta[i] = resolution / std::fabs(d);
    } else {
      t_max[i] = std::numeric_limits<double>::max();
      t_delta[i] = std::numeric_limits<double>::max();
    }
  }

  for (;;) {
    int dim;
    if (t_max[0] < t_max[1])
      dim = t_max[0] < t_max[2] ? 0 : 2;
    else
      dim = t_max[1] < t_max[2] ? 1 : 2;
    current[dim] = static_cast<octomap::key_type>(current[dim] + step[dim]);
    t_max[dim] += t_delta[dim];
    if (current == key_end) break;
    const double travelled = std::min(std::min(t_max[0], t_max[1]), t_max[2]);
    if (travelled > length) break;
    visit(current);
  }
}

void trace_ray(const octomap::OcTree& tree, const point3d& origin, const OcTreeKey& key_origin,
               const point3d& end, KeySink* sink) {
  visit_ray_keys(tree, origin, key_origin, end, [sink](const OcTreeKey& k) { sink->add_free(k); });
}

/// Marks in `core` (a bitmap over `box`) every voxel a ray passes within `radius` metres of the
/// voxel's centre. Strong clearing is limited to these: a ray that only clips a voxel's edge or
/// corner says little about whether the voxel is empty (a surface voxel seen at grazing incidence
/// is clipped by the rays ending just behind it in almost every frame), while a ray through the
/// middle of a voxel would have hit anything filling it.
void mark_core_crossings(const octomap::OcTree& tree, const point3d& origin, const OcTreeKey& key_origin,
                         const std::vector<Ray>& rays, double radius, KeySink* core) {
  const double r2 = radius * radius;
  for (const Ray& ray : rays) {
    const double dx = ray.end.x() - origin.x(), dy = ray.end.y() - origin.y(), dz = ray.end.z() - origin.z();
    const double len = std::sqrt(dx * dx + dy * dy + dz * dz);
    if (!(len > 0.0)) continue;
    const double ux = dx / len, uy = dy / len, uz = dz / len;
    visit_ray_keys(tree, origin, key_origin, ray.end, [&](const OcTreeKey& k) {
      const point3d c = tree.keyToCoord(k);
      const double vx = c.x() - origin.x(), vy = c.y() - origin.y(), vz = c.z() - origin.z();
      const double along = vx * ux + vy * uy + vz * uz;
      // Squared distance from the voxel centre to the ray's line.
      if (vx * vx + vy * vy + vz * vz - along * along <= r2) core->add_free(k);
    });
  }
}

inline uint64_t pack_key(const OcTreeKey& k) {
  return uint64_t{k[0]} | (uint64_t{k[1]} << 16) | (uint64_t{k[2]} << 32);
}

/// Per-frame constants of the dense tracer.
struct DenseTracer {
  const octomap::OcTree* tree;
  point3d origin;
  OcTreeKey key_origin;
  uint64_t packed_origin;
  int64_t origin_index;
  int64_t stride[3];
  double resolution;
};

/// State of one ray in the dense tracer (see trace_dense).
struct Lane {
  double t0, t1, t2, d0, d1, d2;
  uint64_t packed, packed_end;
  int64_t idx;
  int64_t dk[3], di[3];
  float length;
  int guard;
  size_t ray;
};

/// Sets up a lane with the same initialisation arithmetic as computeRayKeys and marks the origin
/// key. Returns false when the ray has no free keys (origin and end in the same voxel).
bool init_lane(const DenseTracer& c, const point3d& end, const OcTreeKey& key_end, uint64_t* bits, Lane* L) {
  if (c.key_origin == key_end) return false;
  bits[c.origin_index >> 6] |= uint64_t{1} << (c.origin_index & 63);
  point3d direction = end - c.origin;
  L->length = static_cast<float>(direction.norm());
  direction /= L->length;
  double t[3], dt[3];
  L->guard = 8;
  for (int i = 0; i < 3; ++i) {
    const float d = direction(i);
    const int step = d > 0.0f ? 1 : (d < 0.0f ? -1 : 0);
    if (step != 0) {
      double border = c.tree->keyToCoord(c.key_origin[i]);
      border += static_cast<float>(step * c.resolution * 0.5);
      t[i] = (border - c.origin(i)) / d;
      dt[i] = c.resolution / std::fabs(d);
    } else {
      t[i] = std::numeric_limits<double>::max();
      dt[i] = std::numeric_limits<double>::max();
    }
    L->dk[i] = static_cast<int64_t>(step) * (int64_t{1} << (16 * i));
    L->di[i] = static_cast<int64_t>(step) * c.stride[i];
    L->guard += std::abs(static_cast<int>(key_end[i]) - static_cast<int>(c.key_origin[i]));
  }
  L->t0 = t[0];
  L->t1 = t[1];
  L->t2 = t[2];
  L->d0 = dt[0];
  L->d1 = dt[1];
  L->d2 = dt[2];
  L->packed = c.packed_origin;
  L->packed_end = pack_key(key_end);
  L->idx = c.origin_index;
  return true;
}

enum class StepResult { kContinue, kDone, kRunaway };

/// One DDA step of computeRayKeys: the axis with the smallest t_max advances (same tie-breaking),
/// keys are packed in one integer (one compare for the end test) and the bitmap index moves
/// incrementally. Axes that do not step get an exact + 0.0, so every t_max sees the same sequence
/// of double additions as in OctoMap.
inline StepResult step_lane(Lane& L, uint64_t* bits) {
  const int a = L.t0 < L.t1, b = L.t0 < L.t2, e = L.t1 < L.t2;
  const int s0 = a & b;
  const int s1 = (a ^ 1) & e;
  const int s2 = (s0 | s1) ^ 1;
  const int dim = s1 + 2 * s2;
  L.t0 += L.d0 * s0;
  L.t1 += L.d1 * s1;
  L.t2 += L.d2 * s2;
  L.packed += static_cast<uint64_t>(L.dk[dim]);
  L.idx += L.di[dim];
  if (L.packed == L.packed_end) return StepResult::kDone;
  if (std::min(std::min(L.t0, L.t1), L.t2) > L.length) return StepResult::kDone;
  if (--L.guard < 0) return StepResult::kRunaway;
  bits[L.idx >> 6] |= uint64_t{1} << (L.idx & 63);
  return StepResult::kContinue;
}

#if defined(__x86_64__) || defined(__i386__)
#define KESTREL_MAP_HAVE_AVX2_KERNEL 1
/// Four rays per AVX2 register, the same DDA per lane: masks replace the axis branch, the
/// non-stepping axes add an exact 0.0 (so every lane's t_max sequence equals OctoMap's), and the
/// packed key / bitmap index of each lane advance by masked 64-bit adds. Lanes that finish take the
/// next ray. `next_ray` hands out ray indices (through the same checks as the scalar path).
template <typename NextRay, typename Runaway>
__attribute__((target("avx2"))) void trace_lanes_avx2(uint64_t* bits, uint64_t scratch_index, NextRay&& next_ray,
                                                      Runaway&& runaway) {
  alignas(32) double t[3][4], d[3][4], len[4];
  alignas(32) int64_t packed[4], packed_end[4], idx[4], dk[3][4], di[3][4], guard[4];
  size_t ray_of[4];
  bool active[4];
  auto park = [&](int l) {  // an idle lane never finishes and writes to a scratch word
    for (int i = 0; i < 3; ++i) {
      t[i][l] = 1.0;
      d[i][l] = 0.0;
      dk[i][l] = 0;
      di[i][l] = 0;
    }
    len[l] = std::numeric_limits<double>::infinity();
    packed[l] = 0;
    packed_end[l] = -1;
    idx[l] = static_cast<int64_t>(scratch_index);
    guard[l] = std::numeric_limits<int64_t>::max();
    active[l] = false;
  };
  auto load = [&](int l) {
    Lane L;
    size_t ray;
    if (!next_ray(&L, &ray)) {
      park(l);
      return;
    }
    t[0][l] = L.t0; t[1][l] = L.t1; t[2][l] = L.t2;
    d[0][l] = L.d0; d[1][l] = L.d1; d[2][l] = L.d2;
    for (int i = 0; i < 3; ++i) {
      dk[i][l] = L.dk[i];
      di[i][l] = L.di[i];
    }
    len[l] = static_cast<double>(L.length);
    packed[l] = static_cast<int64_t>(L.packed);
    packed_end[l] = static_cast<int64_t>(L.packed_end);
    idx[l] = L.idx;
    guard[l] = L.guard;
    ray_of[l] = ray;
    active[l] = true;
  };
  for (int l = 0; l < 4; ++l) load(l);
  for (;;) {
    if (!active[0] && !active[1] && !active[2] && !active[3]) return;
    __m256d t0 = _mm256_load_pd(t[0]), t1 = _mm256_load_pd(t[1]), t2 = _mm256_load_pd(t[2]);
    const __m256d d0 = _mm256_load_pd(d[0]), d1 = _mm256_load_pd(d[1]), d2 = _mm256_load_pd(d[2]);
    const __m256d L = _mm256_load_pd(len);
    __m256i pk = _mm256_load_si256(reinterpret_cast<const __m256i*>(packed));
    const __m256i pe = _mm256_load_si256(reinterpret_cast<const __m256i*>(packed_end));
    __m256i ix = _mm256_load_si256(reinterpret_cast<const __m256i*>(idx));
    __m256i gd = _mm256_load_si256(reinterpret_cast<const __m256i*>(guard));
    const __m256i k0 = _mm256_load_si256(reinterpret_cast<const __m256i*>(dk[0]));
    const __m256i k1 = _mm256_load_si256(reinterpret_cast<const __m256i*>(dk[1]));
    const __m256i k2 = _mm256_load_si256(reinterpret_cast<const __m256i*>(dk[2]));
    const __m256i i0 = _mm256_load_si256(reinterpret_cast<const __m256i*>(di[0]));
    const __m256i i1 = _mm256_load_si256(reinterpret_cast<const __m256i*>(di[1]));
    const __m256i i2 = _mm256_load_si256(reinterpret_cast<const __m256i*>(di[2]));
    const __m256i one = _mm256_set1_epi64x(1);
    const __m256i zero = _mm256_setzero_si256();
    int finished;
    alignas(32) int64_t out_idx[4];
    for (;;) {
      const __m256d a = _mm256_cmp_pd(t0, t1, _CMP_LT_OQ);
      const __m256d b = _mm256_cmp_pd(t0, t2, _CMP_LT_OQ);
      const __m256d e = _mm256_cmp_pd(t1, t2, _CMP_LT_OQ);
      const __m256d s0 = _mm256_and_pd(a, b);
      const __m256d s1 = _mm256_andnot_pd(a, e);
      const __m256d s2 = _mm256_andnot_pd(_mm256_or_pd(s0, s1), _mm256_castsi256_pd(_mm256_set1_epi64x(-1)));
      t0 = _mm256_add_pd(t0, _mm256_and_pd(d0, s0));
      t1 = _mm256_add_pd(t1, _mm256_and_pd(d1, s1));
      t2 = _mm256_add_pd(t2, _mm256_and_pd(d2, s2));
      const __m256i m0 = _mm256_castpd_si256(s0), m1 = _mm256_castpd_si256(s1), m2 = _mm256_castpd_si256(s2);
      pk = _mm256_add_epi64(pk, _mm256_or_si256(_mm256_or_si256(_mm256_and_si256(k0, m0), _mm256_and_si256(k1, m1)),
                                                _mm256_and_si256(k2, m2)));
      ix = _mm256_add_epi64(ix, _mm256_or_si256(_mm256_or_si256(_mm256_and_si256(i0, m0), _mm256_and_si256(i1, m1)),
                                                _mm256_and_si256(i2, m2)));
      gd = _mm256_sub_epi64(gd, one);
      const __m256d travelled = _mm256_min_pd(_mm256_min_pd(t0, t1), t2);
      const __m256i done = _mm256_or_si256(
          _mm256_or_si256(_mm256_cmpeq_epi64(pk, pe), _mm256_castpd_si256(_mm256_cmp_pd(travelled, L, _CMP_GT_OQ))),
          _mm256_cmpgt_epi64(zero, gd));
      finished = _mm256_movemask_pd(_mm256_castsi256_pd(done));
      _mm256_store_si256(reinterpret_cast<__m256i*>(out_idx), ix);
      if (finished) break;
      for (int l = 0; l < 4; ++l) bits[out_idx[l] >> 6] |= uint64_t{1} << (out_idx[l] & 63);
    }
    _mm256_store_pd(t[0], t0);
    _mm256_store_pd(t[1], t1);
    _mm256_store_pd(t[2], t2);
    _mm256_store_si256(reinterpret_cast<__m256i*>(packed), pk);
    _mm256_store_si256(reinterpret_cast<__m256i*>(idx), ix);
    _mm256_store_si256(reinterpret_cast<__m256i*>(guard), gd);
    for (int l = 0; l < 4; ++l) {
      if (!(finished & (1 << l))) {
        bits[out_idx[l] >> 6] |= uint64_t{1} << (out_idx[l] & 63);
        continue;
      }
      if (!active[l]) continue;  // cannot happen for a parked lane; kept for safety
      const bool hit_end = packed[l] == packed_end[l];
      const bool too_long = std::min(std::min(t[0][l], t[1][l]), t[2][l]) > len[l];
      if (!hit_end && !too_long) runaway(ray_of[l]);  // guard tripped: checked tracer redoes it
      load(l);
    }
  }
}
#endif

/// Builds the rays of a frame exactly as OccupancyOcTreeBase::computeUpdate decides them.
void build_rays(const std::vector<point3d>& points, const std::vector<point3d>& free_ends,
                const point3d& origin, double max_range, std::vector<Ray>* rays) {
  rays->clear();
  rays->reserve(points.size() + free_ends.size());
  auto truncated = [&](const point3d& p) {
    const point3d direction = (p - origin).normalized();
    return origin + direction * static_cast<float>(max_range);
  };
  for (const point3d& p : points) {
    if (max_range < 0.0 || (p - origin).norm() <= max_range)
      rays->push_back({p, true});
    else
      rays->push_back({truncated(p), false});
  }
  // A free end within range bounds a no-return ray (known free space stops there); beyond range it
  // is cut exactly like a too-far endpoint. Neither marks occupancy.
  for (const point3d& p : free_ends) {
    if (max_range < 0.0 || (p - origin).norm() <= max_range)
      rays->push_back({p, false});
    else
      rays->push_back({truncated(p), false});
  }
}

KeyBox compute_box(const octomap::OcTree& tree, const std::vector<Ray>& rays, const OcTreeKey& key_origin) {
  KeyBox box;
  int lo[3] = {key_origin[0], key_origin[1], key_origin[2]};
  int hi[3] = {key_origin[0], key_origin[1], key_origin[2]};
  OcTreeKey k;
  for (const Ray& r : rays) {
    if (!tree.coordToKeyChecked(r.end, k)) continue;
    for (int i = 0; i < 3; ++i) {
      lo[i] = std::min(lo[i], static_cast<int>(k[i]));
      hi[i] = std::max(hi[i], static_cast<int>(k[i]));
    }
  }
  // The DDA can step one voxel past the end key through discretisation error; keep a margin.
  constexpr int kMargin = 2;
  double cells = 1.0;
  for (int i = 0; i < 3; ++i) {
    box.lo[i] = lo[i] - kMargin;
    box.n[i] = hi[i] - lo[i] + 1 + 2 * kMargin;
    cells *= box.n[i];
  }
  box.dense = cells <= 512.0 * 1024 * 1024;  // 64 MB per bitmap at most
  return box;
}

struct Item {
  uint64_t code;
  float update;
  bool skip;
  bool strong;  ///< a free update that may use the dynamic clearing miss
};

struct UpdateContext {
  octomap::OcTree* tree;
  float clamp_min;
  float clamp_max;
  float occ_threshold;
  float dynamic_clear;
  std::vector<LeafRecord>* changed;
  const HitHistory* history = nullptr;  ///< non-null: the hit-memory rule (dynamic_clear_max_hits)
  unsigned max_hits = 0;
  unsigned floor_hits = 0;
  unsigned confident_hits = 0;          ///< 0 = off; see IntegratorOptions::dynamic_clear_confident_hits
  float floor = 0.0f;                   ///< lowest log-odds free rays give a voxel hit >= floor_hits times
  size_t skipped = 0;
  size_t boosted = 0;
};

/// What a key's update does to a voxel holding `current`: the log-odds to add and the lower clamp.
struct Decision {
  float update;
  float lower;
  bool boosted;
};

inline Decision decide(const UpdateContext& c, const Item& item, float current) {
  Decision d{item.update, c.clamp_min, false};
  if (!(c.dynamic_clear < 0.0f && item.update < 0.0f)) return d;
  if (c.history == nullptr) {
    if (item.strong && current > c.occ_threshold) d = {c.dynamic_clear, c.clamp_min, true};
    return d;
  }
  // Below the floor and free, a voxel follows OctoMap's rule whatever its record: no lookup.
  if (current < c.floor && current <= c.occ_threshold) return d;
  const unsigned hits = c.history->count(item.code);
  if (item.strong && current > c.occ_threshold && hits < c.max_hits) {
    d.update = c.dynamic_clear;
    d.boosted = true;
  }
  if (hits >= c.floor_hits) {
    d.lower = c.floor;
    // Half the miss for a voxel hit often (that is not being boosted away): a hit then outweighs
    // four see-through updates instead of two, which a plate most rays pass needs.
    if (!d.boosted) d.update = 0.5f * item.update;
  }
  if (c.confident_hits > 0 && hits > c.confident_hits && !d.boosted)
    d.update *= static_cast<float>(c.confident_hits) / static_cast<float>(hits);
  return d;
}

inline bool aborts(const UpdateContext& c, const Decision& d, float current) {
  return (d.update >= 0.0f && current >= c.clamp_max) || (d.update <= 0.0f && current <= d.lower);
}

/// One descent over Morton-sorted unique keys [begin, end) below `node` (at `depth`).
/// Returns true when a leaf under the node changed (the node is then pruned or refreshed).
bool update_recursive(UpdateContext& c, OcTreeNode* node, unsigned depth, Item* begin, Item* end,
                      bool just_created) {
  octomap::OcTree& tree = *c.tree;
  if (depth == 16) {
    Item& item = *begin;  // keys are unique, so exactly one item reaches a leaf
    Decision d{item.update, c.clamp_min, false};
    if (!just_created) {
      const float current = node->getLogOdds();
      d = decide(c, item, current);
      if (aborts(c, d, current)) {
        ++c.skipped;
        return false;
      }
      c.boosted += d.boosted;
    }
    node->addValue(d.update);
    if (node->getLogOdds() < d.lower)
      node->setLogOdds(d.lower);
    else if (node->getLogOdds() > c.clamp_max)
      node->setLogOdds(c.clamp_max);
    if (c.changed) c.changed->push_back({key_from_morton(item.code), 16, node->getLogOdds()});
    return true;
  }

  if (!just_created && !tree.nodeHasChildren(node)) {
    // A pruned node covers all these keys with one value: decide OctoMap's early abort for each
    // key against it before expanding (expansion copies the value, so it is the value every key sees).
    const float current = node->getLogOdds();
    bool any = false;
    for (Item* it = begin; it != end; ++it) {
      if (it->skip) continue;
      it->skip = aborts(c, decide(c, *it, current), current);
      if (it->skip) ++c.skipped;
      any = any || !it->skip;
    }
    if (!any) return false;
    tree.expandNode(node);
  }

  const size_t changed_before = c.changed ? c.changed->size() : 0;
  bool touched = false;
  for (Item* it = begin; it != end;) {
    const unsigned pos = child_index(it->code, depth);
    Item* group_end = it + 1;
    bool all_skipped = it->skip;
    while (group_end != end && child_index(group_end->code, depth) == pos) {
      all_skipped = all_skipped && group_end->skip;
      ++group_end;
    }
    if (!all_skipped) {
      OcTreeNode* child;
      bool created = false;
      if (tree.nodeChildExists(node, pos)) {
        child = tree.getNodeChild(node, pos);
      } else {
        child = tree.createNodeChild(node, pos);
        created = true;
      }
      // Skipped items inside a group still need to be ignored at the leaves below.
      if (std::any_of(it, group_end, [](const Item& x) { return x.skip; })) {
        std::vector<Item> kept;
        for (Item* x = it; x != group_end; ++x)
          if (!x->skip) kept.push_back(*x);
        touched = update_recursive(c, child, depth + 1, kept.data(), kept.data() + kept.size(), created) ||
                  touched;
      } else {
        touched = update_recursive(c, child, depth + 1, it, group_end, created) || touched;
      }
    }
    it = group_end;
  }
  if (!touched) return false;
  if (tree.pruneNode(node)) {
    if (c.changed) {
      c.changed->resize(changed_before);
      c.changed->push_back({node_key(key_from_morton(begin->code), depth), static_cast<uint8_t>(depth),
                            node->getLogOdds()});
    }
  } else {
    node->updateOccupancyChildren();
  }
  return true;
}

/// Collects the set bits of a bitmap as Morton-coded items.
void append_items(const KeyBox& box, const std::vector<uint64_t>& bits, float update, bool strong,
                  std::vector<Item>* out) {
  const size_t nx = box.n[0], ny = box.n[1];
  for (size_t w = 0; w < bits.size(); ++w) {
    uint64_t word = bits[w];
    while (word) {
      const int b = __builtin_ctzll(word);
      word &= word - 1;
      const size_t idx = w * 64 + static_cast<size_t>(b);
      const size_t x = idx % nx;
      const size_t y = (idx / nx) % ny;
      const size_t z = idx / (nx * ny);
      const OcTreeKey k(static_cast<uint16_t>(box.lo[0] + static_cast<int>(x)),
                        static_cast<uint16_t>(box.lo[1] + static_cast<int>(y)),
                        static_cast<uint16_t>(box.lo[2] + static_cast<int>(z)));
      out->push_back({morton_code(k), update, false, strong});
    }
  }
}

void radix_sort(std::vector<Item>* items) {
  // LSD radix sort on the 48-bit Morton code, 3 passes of 16 bits.
  std::vector<Item> tmp(items->size());
  std::vector<uint32_t> count(65536);
  for (int pass = 0; pass < 3; ++pass) {
    const int shift = 16 * pass;
    std::fill(count.begin(), count.end(), 0u);
    for (const Item& it : *items) ++count[(it.code >> shift) & 0xFFFF];
    uint32_t sum = 0;
    for (uint32_t& c : count) {
      const uint32_t v = c;
      c = sum;
      sum += v;
    }
    for (const Item& it : *items) tmp[count[(it.code >> shift) & 0xFFFF]++] = it;
    items->swap(tmp);
  }
}

bool avx2_available() {
#ifdef KESTREL_MAP_HAVE_AVX2_KERNEL
  static const bool ok = __builtin_cpu_supports("avx2");
  return ok;
#else
  return false;
#endif
}

}  // namespace

uint64_t morton_code(const OcTreeKey& key) {
  return spread_bits(key[0]) | (spread_bits(key[1]) << 1) | (spread_bits(key[2]) << 2);
}

HitHistory::HitHistory(size_t max_voxels) : max_voxels_(max_voxels) {}

size_t HitHistory::find_slot(uint64_t morton) const {
  const size_t mask = slots_.size() - 1;
  // Fibonacci hashing: neighbouring Morton codes (neighbouring voxels) spread over the table.
  size_t i = static_cast<size_t>((morton * 0x9E3779B97F4A7C15ull) >> 20) & mask;
  while (slots_[i] != 0 && (slots_[i] >> 8) != morton) i = (i + 1) & mask;
  return i;
}

unsigned HitHistory::count(uint64_t morton) const {
  if (size_ == 0) return 0;
  return static_cast<unsigned>(slots_[find_slot(morton)] & 0xFF);
}

void HitHistory::add_hit(uint64_t morton, unsigned hits) {
  if (hits == 0) return;
  if (slots_.empty() || 2 * (size_ + 1) > slots_.size()) grow();
  const size_t i = find_slot(morton);
  if (slots_[i] == 0) {
    if (size_ >= max_voxels_) {
      ++dropped_;
      return;
    }
    ++size_;
    slots_[i] = (morton << 8) | std::min(hits, 255u);
    return;
  }
  const unsigned n = std::min(static_cast<unsigned>(slots_[i] & 0xFF) + hits, 255u);
  slots_[i] = (slots_[i] & ~uint64_t{0xFF}) | n;
}

void HitHistory::grow() {
  // Past the record limit the table stops growing (new voxels are dropped in add_hit).
  if (!slots_.empty() && size_ >= max_voxels_) return;
  std::vector<uint64_t> old;
  old.swap(slots_);
  slots_.assign(old.empty() ? 1024 : old.size() * 2, 0);
  for (uint64_t v : old)
    if (v != 0) slots_[find_slot(v >> 8)] = v;
}

void HitHistory::clear() {
  slots_.clear();
  slots_.shrink_to_fit();
  size_ = 0;
  dropped_ = 0;
}

void seed_hit_history(const octomap::OcTree& tree, HitHistory* history) {
  const double hit = tree.getProbHitLog();
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!tree.isNodeOccupied(*it)) continue;
    const unsigned hits = static_cast<unsigned>(std::min(255.0, std::ceil(it->getLogOdds() / hit - 1e-4)));
    // A pruned leaf stands for every finest voxel of its cube.
    const unsigned low = 16u - static_cast<unsigned>(it.getDepth());
    const OcTreeKey c = it.getKey();
    const int half = low == 0 ? 0 : 1 << (low - 1);
    const int n = 1 << low;
    for (int dz = 0; dz < n; ++dz)
      for (int dy = 0; dy < n; ++dy)
        for (int dx = 0; dx < n; ++dx)
          history->add_hit(morton_code(OcTreeKey(static_cast<uint16_t>(c[0] - half + dx),
                                                 static_cast<uint16_t>(c[1] - half + dy),
                                                 static_cast<uint16_t>(c[2] - half + dz))),
                           std::max(hits, 1u));
  }
}

FastIntegrator::FastIntegrator(IntegratorOptions options) : options_(options) {
  if (options_.threads < 1) options_.threads = 1;
  if (!(options_.dynamic_clear_log_odds <= 0.0f))
    throw std::invalid_argument("dynamic_clear_log_odds must be <= 0");
  if (!(options_.dynamic_clear_core_radius >= 0.0))
    throw std::invalid_argument("dynamic_clear_core_radius must be >= 0");
  if (options_.dynamic_clear_max_hits < 0 || options_.dynamic_clear_max_hits > 255)
    throw std::invalid_argument("dynamic_clear_max_hits must be in [0, 255]");
  if (options_.dynamic_clear_floor_hits < 1 || options_.dynamic_clear_floor_hits > 255)
    throw std::invalid_argument("dynamic_clear_floor_hits must be in [1, 255]");
  if (options_.dynamic_clear_confident_hits < 0 || options_.dynamic_clear_confident_hits > 255)
    throw std::invalid_argument("dynamic_clear_confident_hits must be in [0, 255]");
}

IntegrationStats FastIntegrator::insert(octomap::OcTree& tree, const std::vector<point3d>& points,
                                        const point3d& origin, const std::vector<point3d>& free_ray_ends,
                                        std::vector<LeafRecord>* changed, HitHistory* history) {
  IntegrationStats stats;
  stats.points = points.size();
  stats.free_rays = free_ray_ends.size();
  if (changed) changed->clear();
  OcTreeKey key_origin;
  if (!tree.coordToKeyChecked(origin, key_origin)) return stats;  // OctoMap skips every ray too

  std::vector<Ray> rays;
  build_rays(points, free_ray_ends, origin, options_.max_range, &rays);
  const KeyBox box = compute_box(tree, rays, key_origin);

  DenseTracer tracer{&tree, origin, key_origin, pack_key(key_origin), 0, {1, box.n[0], int64_t{box.n[0]} * box.n[1]},
                     tree.getResolution()};
  if (box.dense)
    tracer.origin_index = (int64_t{key_origin[2]} - box.lo[2]) * tracer.stride[2] +
                          (int64_t{key_origin[1]} - box.lo[1]) * tracer.stride[1] + (key_origin[0] - box.lo[0]);
  const bool use_avx2 = avx2_available() && !options_.force_scalar;
  stats.kernel = use_avx2 && box.dense ? "avx2" : "scalar";
  // Trace rays in parallel chunks, one sink per worker.
  const int threads = rays.size() < 4096 ? 1 : options_.threads;
  stats.threads_used = threads;
  std::vector<KeySink> sinks(threads);
  auto work = [&](int t) {
    KeySink& sink = sinks[t];
    sink.reset(box);
    // One spare word past the bitmap: parked AVX2 lanes write there.
    const uint64_t scratch_index = sink.free_bits.size() * 64;
    sink.free_bits.push_back(0);
    const size_t begin = rays.size() * t / threads;
    const size_t end = rays.size() * (t + 1) / threads;
    uint64_t* bits = sink.free_bits.data();
    // Several rays advance in lock-step (each with its own state) so that the out-of-order core
    // overlaps their dependency chains; a lane that finishes takes the next ray.
    constexpr int kLanes = 4;
    Lane lanes[kLanes];
    bool active[kLanes] = {false, false, false, false};
    size_t next = begin;
    auto refill = [&](int l) {
      OcTreeKey k;
      while (next < end) {
        const size_t i = next++;
        const Ray& r = rays[i];
        if (!tree.coordToKeyChecked(r.end, k)) continue;  // OctoMap skips such rays entirely
        if (r.occupied_end) sink.add_occupied(k);
        if (!box.dense) {
          trace_ray(tree, origin, key_origin, r.end, &sink);
          continue;
        }
        if (init_lane(tracer, r.end, k, bits, &lanes[l])) {
          lanes[l].ray = i;
          active[l] = true;
          return;
        }
      }
      active[l] = false;
    };
#ifdef KESTREL_MAP_HAVE_AVX2_KERNEL
    if (use_avx2 && box.dense) {
      auto next_ray = [&](Lane* L, size_t* ray) {
        OcTreeKey k;
        while (next < end) {
          const size_t i = next++;
          const Ray& r = rays[i];
          if (!tree.coordToKeyChecked(r.end, k)) continue;
          if (r.occupied_end) sink.add_occupied(k);
          if (init_lane(tracer, r.end, k, bits, L)) {
            *ray = i;
            return true;
          }
        }
        return false;
      };
      auto runaway = [&](size_t i) { trace_ray(tree, origin, key_origin, rays[i].end, &sink); };
      trace_lanes_avx2(bits, scratch_index, next_ray, runaway);
      return;
    }
#endif
    int n_active = 0;
    for (int l = 0; l < kLanes; ++l) {
      refill(l);
      n_active += active[l];
    }
    while (n_active > 0) {
      for (int l = 0; l < kLanes; ++l) {
        if (!active[l]) continue;
        const StepResult res = step_lane(lanes[l], bits);
        if (res == StepResult::kContinue) continue;
        if (res == StepResult::kRunaway) trace_ray(tree, origin, key_origin, rays[lanes[l].ray].end, &sink);
        refill(l);
        if (!active[l]) --n_active;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();

  for (KeySink& sink : sinks) sink.free_bits.pop_back();  // the AVX2 scratch word
  // Merge: OR the bitmaps, then occupied wins over free.
  KeySink& merged = sinks[0];
  for (int t = 1; t < threads; ++t) {
    for (size_t w = 0; w < merged.free_bits.size(); ++w) {
      merged.free_bits[w] |= sinks[t].free_bits[w];
      merged.occ_bits[w] |= sinks[t].occ_bits[w];
    }
    merged.free_overflow.insert(merged.free_overflow.end(), sinks[t].free_overflow.begin(),
                                sinks[t].free_overflow.end());
    merged.occ_overflow.insert(merged.occ_overflow.end(), sinks[t].occ_overflow.begin(),
                               sinks[t].occ_overflow.end());
  }
  for (size_t w = 0; w < merged.free_bits.size(); ++w) merged.free_bits[w] &= ~merged.occ_bits[w];

  const float hit = tree.getProbHitLog();
  const float miss = tree.getProbMissLog();
  std::vector<Item> items;
  const bool core_only = options_.dynamic_clear_log_odds < 0.0f && options_.dynamic_clear_core_radius > 0.0 &&
                         box.dense;
  if (core_only) {
    KeySink core;
    core.reset(box);
    mark_core_crossings(tree, origin, key_origin, rays, options_.dynamic_clear_core_radius * tree.getResolution(),
                        &core);
    // Split the free set into centre-crossed (strong) and only clipped (plain miss) voxels.
    std::vector<uint64_t>& strong_bits = core.free_bits;
    for (size_t w = 0; w < merged.free_bits.size(); ++w) {
      strong_bits[w] &= merged.free_bits[w];
      merged.free_bits[w] &= ~strong_bits[w];
    }
    append_items(box, strong_bits, miss, true, &items);
    append_items(box, merged.free_bits, miss, false, &items);
  } else {
    append_items(box, merged.free_bits, miss, true, &items);
  }
  append_items(box, merged.occ_bits, hit, false, &items);
  if (!merged.free_overflow.empty() || !merged.occ_overflow.empty()) {
    auto uniq = [](std::vector<uint64_t>& v) {
      std::sort(v.begin(), v.end());
      v.erase(std::unique(v.begin(), v.end()), v.end());
    };
    uniq(merged.free_overflow);
    uniq(merged.occ_overflow);
    stats.overflow_keys = merged.free_overflow.size() + merged.occ_overflow.size();
    for (uint64_t code : merged.free_overflow)
      if (!std::binary_search(merged.occ_overflow.begin(), merged.occ_overflow.end(), code))
        items.push_back({code, miss, false, true});
    for (uint64_t code : merged.occ_overflow) items.push_back({code, hit, false, false});
  }
  for (const Item& it : items) (it.update > 0.0f ? stats.occupied_keys : stats.free_keys)++;
  if (items.empty()) return stats;
  radix_sort(&items);

  UpdateContext ctx{&tree,
                    static_cast<float>(tree.getClampingThresMinLog()),
                    static_cast<float>(tree.getClampingThresMaxLog()),
                    static_cast<float>(tree.getOccupancyThresLog()),
                    options_.dynamic_clear_log_odds,
                    changed};
  if (history != nullptr && options_.dynamic_clear_log_odds < 0.0f && options_.dynamic_clear_max_hits > 0) {
    ctx.history = history;
    ctx.max_hits = static_cast<unsigned>(options_.dynamic_clear_max_hits);
    ctx.floor_hits = static_cast<unsigned>(std::max(options_.dynamic_clear_floor_hits, 1));
    ctx.confident_hits = static_cast<unsigned>(std::max(options_.dynamic_clear_confident_hits, 0));
    // One miss under the threshold: a hit (log-odds > -miss for any prob_hit > 1 - prob_miss)
    // lifts such a voxel back over it.
    ctx.floor = std::max(ctx.occ_threshold + miss, ctx.clamp_min);
    // A key is hit or free in a frame, never both, so counting this frame's hits first cannot
    // change a decision about a free key of the same frame.
    for (const Item& it : items)
      if (it.update > 0.0f) history->add_hit(it.code);
  }
  bool root_created = false;
  OcTreeNode* root = ensure_root(tree, &root_created);
  update_recursive(ctx, root, 0, items.data(), items.data() + items.size(), root_created);
  stats.skipped_keys = ctx.skipped;
  stats.boosted_keys = ctx.boosted;
  return stats;
}

namespace {

struct RecordItem {
  uint64_t code;
  LeafRecord record;
};

/// Turns `node` into a leaf with value `log_odds`, freeing its whole subtree through OctoMap's
/// own pruneNode so that node bookkeeping (tree size, child arrays) stays consistent.
void make_leaf(octomap::OcTree& tree, OcTreeNode* node, float log_odds) {
  if (tree.nodeHasChildren(node)) {
    for (unsigned i = 0; i < 8; ++i) {
      OcTreeNode* child = tree.nodeChildExists(node, i) ? tree.getNodeChild(node, i) : tree.createNodeChild(node, i);
      make_leaf(tree, child, log_odds);
    }
    tree.pruneNode(node);
  }
  node->setLogOdds(log_odds);
}

void apply_recursive(octomap::OcTree& tree, OcTreeNode* node, unsigned depth, const RecordItem* begin,
                     const RecordItem* end, bool just_created) {
  if (begin->record.depth == depth) {
    if (end - begin != 1) throw std::invalid_argument("octree delta: overlapping records");
    make_leaf(tree, node, begin->record.log_odds);
    return;
  }
  if (!just_created && !tree.nodeHasChildren(node)) tree.expandNode(node);
  for (const RecordItem* it = begin; it != end;) {
    const unsigned pos = child_index(it->code, depth);
    const RecordItem* group_end = it + 1;
    while (group_end != end && child_index(group_end->code, depth) == pos) ++group_end;
    bool created = false;
    OcTreeNode* child;
    if (tree.nodeChildExists(node, pos)) {
      child = tree.getNodeChild(node, pos);
    } else {
      child = tree.createNodeChild(node, pos);
      created = true;
    }
    apply_recursive(tree, child, depth + 1, it, group_end, created);
    it = group_end;
  }
  if (!tree.pruneNode(node)) node->updateOccupancyChildren();
}

}  // namespace

void apply_leaf_records(octomap::OcTree& tree, std::vector<LeafRecord> records) {
  if (records.empty()) return;
  std::vector<RecordItem> items;
  items.reserve(records.size());
  for (const LeafRecord& r : records) {
    if (r.depth > 16) throw std::invalid_argument("octree delta: depth > 16");
    if (!std::isfinite(r.log_odds)) throw std::invalid_argument("octree delta: non-finite log-odds");
    // Morton code of the first finest-level key inside the node: its range is [code, code + 8^(16-d)).
    const OcTreeKey centre = node_key(r.key, r.depth);
    const unsigned low = 16u - r.depth;
    const uint16_t mask = static_cast<uint16_t>(low >= 16 ? 0 : (0xFFFFu << low));
    const OcTreeKey first(static_cast<uint16_t>(centre[0] & mask), static_cast<uint16_t>(centre[1] & mask),
                          static_cast<uint16_t>(centre[2] & mask));
    items.push_back({morton_code(first), r});
  }
  std::sort(items.begin(), items.end(),
            [](const RecordItem& a, const RecordItem& b) { return a.code < b.code; });
  for (size_t i = 1; i < items.size(); ++i) {
    const unsigned low = 16u - items[i - 1].record.depth;
    const uint64_t span = low >= 16 ? (uint64_t{1} << 48) : (uint64_t{1} << (3 * low));
    if (items[i].code < items[i - 1].code + span)
      throw std::invalid_argument("octree delta: overlapping records");
  }
  bool created = false;
  OcTreeNode* root = ensure_root(tree, &created);
  apply_recursive(tree, root, 0, items.data(), items.data() + items.size(), created);
}

std::vector<LeafRecord> collect_leaves(const octomap::OcTree& tree) {
  std::vector<LeafRecord> out;
  out.reserve(tree.getNumLeafNodes());
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it)
    out.push_back({it.getKey(), static_cast<uint8_t>(it.getDepth()), it->getLogOdds()});
  return out;
}

bool trees_identical(const octomap::OcTree& a, const octomap::OcTree& b, std::string* why) {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (a.getResolution() != b.getResolution()) return fail("resolution differs");
  if (a.size() != b.size())
    return fail("node count differs: " + std::to_string(a.size()) + " vs " + std::to_string(b.size()));
  const auto la = collect_leaves(a);
  const auto lb = collect_leaves(b);
  if (la.size() != lb.size())
    return fail("leaf count differs: " + std::to_string(la.size()) + " vs " + std::to_string(lb.size()));
  for (size_t i = 0; i < la.size(); ++i) {
    uint32_t va, vb;
    std::memcpy(&va, &la[i].log_odds, 4);
    std::memcpy(&vb, &lb[i].log_odds, 4);
    if (!(la[i].key == lb[i].key) || la[i].depth != lb[i].depth || va != vb) {
      std::ostringstream m;
      m << "leaf " << i << " differs: key (" << la[i].key[0] << "," << la[i].key[1] << "," << la[i].key[2]
        << ") d" << int(la[i].depth) << " v" << la[i].log_odds << " vs (" << lb[i].key[0] << "," << lb[i].key[1]
        << "," << lb[i].key[2] << ") d" << int(lb[i].depth) << " v" << lb[i].log_odds;
      return fail(m.str());
    }
  }
  // Inner nodes too: OctoMap's full serialisation holds every node's value and child layout.
  std::ostringstream sa, sb;
  a.writeData(sa);
  b.writeData(sb);
  if (sa.str() != sb.str()) return fail("serialised trees differ (inner node values or layout)");
  return true;
}

}  // namespace kestrel::octomap_mapper
