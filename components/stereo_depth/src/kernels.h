// Inner loops of the matchers (internal). Every kernel has a portable scalar version and,
// where compiled in, an SSE2 (x86-64 baseline) or NEON version and optional AVX2 version
// (runtime dispatch). All versions produce bit-identical results; tests check that.
//
// Layout conventions: a cost row holds W pixels x D disparities with d fastest
// (cost[x * D + k] is the cost of disparity min_d + k at column x). Right-image rows are
// passed reversed and padded ("rrev"): rrev[j] = right[W - 1 - j] for j < W, 0 after, so
// that right[x - min_d - k] = rrev[W - 1 - x + min_d + k] is contiguous in k.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace kestrel::stereo::detail {

enum class Isa { kScalar, kSse2, kNeon, kAvx2 };
Isa choose_isa(bool force_scalar);
std::string isa_name(Isa isa);

/// colsum[x*D+k] (+|-)= |left[x] - right[x - min_d - k]| for x in [0, W).
void accumulate_absdiff(const uint8_t* left, const uint8_t* rrev, int W, int D, int min_d, bool subtract,
                        uint16_t* colsum, Isa isa);
/// One sliding-window step: colsum[x*D+k] += |l_add[x] - r_add(x-min_d-k)| - |l_sub[x] - r_sub(x-min_d-k)|
/// (16-bit wrap-around, same result as an add and a subtract pass).
void update_absdiff(const uint8_t* l_add, const uint8_t* rrev_add, const uint8_t* l_sub, const uint8_t* rrev_sub, int W,
                    int D, int min_d, uint16_t* colsum, Isa isa);
/// Same with squared differences into 32-bit sums.
void accumulate_sqdiff(const uint8_t* left, const uint8_t* rrev, int W, int D, int min_d, bool subtract,
                       int32_t* colsum, Isa isa);
/// out[x*D+k] = sum of colsum[(x-r..x+r)*D+k] for x in [r, W-r); other columns untouched.
void box_filter_row(const uint16_t* colsum, int W, int D, int r, uint16_t* out, Isa isa);
void box_filter_row(const int32_t* colsum, int W, int D, int r, int32_t* out, Isa isa);

/// Winner-take-all for one row (see RowSelector in matcher_internal.h for the semantics).
struct SelectParams {
  int W = 0, D = 0, min_d = 0;
  int margin = 0;           ///< candidate k valid iff x - margin - min_d - k >= 0
  int x_begin = 0, x_end = 0;
  int uniqueness = 0;       ///< percent
  bool subpixel = true;
  bool lr_check = true;
  int lr_max_diff = 1;
  /// Upper bound of any cost in the row (16-bit rows): lets the AVX2 selection use signed lanes.
  int max_cost = 65535;
};
/// Writes out[x] for x in [0, W) (NaN outside [x_begin, x_end) and for rejected pixels).
/// `scratch` is reused between calls.
struct SelectScratch {
  std::vector<uint16_t> rcost16;
  std::vector<int16_t> rdisp;
  std::vector<int32_t> rcost32;
  std::vector<float> rcostf;
  std::vector<int16_t> best;  ///< integer disparity per column, -1 = invalid
};
void select_row(const uint16_t* cost, const SelectParams& p, float* out, SelectScratch* s, Isa isa);
void select_row(const int32_t* cost, const SelectParams& p, float* out, SelectScratch* s, Isa isa);
void select_row(const float* cost, const SelectParams& p, float* out, SelectScratch* s, Isa isa);

/// Centre-symmetric census over 9x7 (31 comparisons of pixel pairs mirrored through the
/// centre), as 4 byte planes: plane p holds bits 8p..8p+7 of each pixel, row-major W*H.
void census_cs9x7(const uint8_t* img, int W, int H, int stride, uint8_t* planes[4], Isa isa);
/// cost[x*D+k] = popcount(census_l(x) ^ census_r(x - min_d - k)) (0..31); rrev_planes are the
/// right row planes reversed and padded as described above.
void census_cost_row(const uint8_t* const lplanes[4], const uint8_t* const rrev_planes[4], int W, int D,
                     int min_d, uint8_t* cost, Isa isa);
/// Birchfield-Tomasi sampling-insensitive dissimilarity, clipped at 63. lmin/lmax are the
/// min/max of each left pixel and its half-pixel interpolations, the r* arrays the same for
/// the reversed right row.
void bt_cost_row(const uint8_t* left, const uint8_t* lmin, const uint8_t* lmax, const uint8_t* rrev,
                 const uint8_t* rrev_min, const uint8_t* rrev_max, int W, int D, int min_d, uint8_t* cost,
                 Isa isa);

/// One SGM path step for one pixel: lr[k] = c[k] + min(lp[k], lp[k-1] + P1, lp[k+1] + P1,
/// min_lp + P2) - min_lp, 8-bit. lp and lr point at data with one readable pad byte before
/// and after holding 255. If sum != nullptr, sum[k] += lr[k] (sum[k] = lr[k] when sum_init).
/// If out8 != nullptr, lr is also copied there (unpadded). Returns min_k lr[k].
uint8_t sgm_path_step(const uint8_t* c, const uint8_t* lp, uint8_t min_lp, uint8_t* lr, int D, int P1, int P2,
                      uint16_t* sum, bool sum_init, uint8_t* out8, Isa isa);
/// One SGM path direction over a whole image row (same arithmetic as sgm_path_step).
/// Slots: per pixel `stride` bytes with the D costs at offset 16 and 255 pads at 15 and 16+D;
/// slot index x+1 holds column x (slots 0 and W+1 are "outside" predecessors with zero costs).
/// Vertical/diagonal (horizontal == false): lr(x) from prev slot (x - dx) of the previous row.
/// Horizontal: cur is a 3-slot scratch (slot 0 outside), traversal right-to-left when dx < 0.
/// sum/out8 are W*D arrays (nullable); mins has W+2 entries like the slots.
struct PathRowArgs {
  const uint8_t* cost = nullptr;
  int W = 0, D = 0, stride = 0, dx = 0, P1 = 0, P2 = 0;
  bool horizontal = false;
  const uint8_t* prev = nullptr;
  const uint8_t* prev_min = nullptr;
  uint8_t* cur = nullptr;
  uint8_t* cur_min = nullptr;
  uint16_t* sum = nullptr;
  bool sum_init = false;
  uint8_t* out8 = nullptr;
};
void sgm_path_row(const PathRowArgs& a, Isa isa);
/// sum[k] += a[k] for k < n.
void add_u8_to_u16(const uint8_t* a, uint16_t* sum, size_t n, Isa isa);

/// Buffers of the fused AVX2 SGM, kept between frames (no page faults per frame).
struct SgmFusedWorkspace {
  std::vector<uint8_t> down8;     ///< 4 paths: downward path costs of every band row
  std::vector<uint16_t> down16;   ///< 8 paths: sum of the three downward paths of every band row
  std::vector<uint8_t> slots;     ///< row-local previous/current rows of the vertical/diagonal paths
  std::vector<uint8_t> mins;      ///< their per-pixel minima
  std::vector<uint8_t> row_cost;  ///< cost row kept between the two horizontal sweeps
  std::vector<uint8_t> bt_cost;   ///< precomputed BT cost row
  std::vector<uint16_t> sum;      ///< row-local 16-bit sum of all paths
};
/// Cost input of the fused SGM: census byte planes of the left row and the reversed, padded
/// right row (census == true), or a callback writing a full W x D cost row (BT).
struct SgmFusedCost {
  bool census = true;
  int census_invalid = 31;
  std::function<void(int y, const uint8_t* l[4], const uint8_t* r[4])> planes;
  std::function<void(int y, uint8_t* cost)> row;
};
/// Whole SGM band (rows [work_begin, work_end), disparities written for [out_begin, out_end))
/// with the AVX2 kernels: cost computation fused into the path sweeps, horizontal path costs
/// kept in registers, both horizontal directions and the selection fused per row. Same
/// arithmetic as the scalar path (bit-identical output). Returns false when AVX2 is not
/// compiled in or not usable for these sizes (caller falls back).
bool sgm_band_fused_avx2(const SgmFusedCost& cost, int W, int D, int min_d, int P1, int P2, bool eight_paths,
                         int work_begin, int work_end, int out_begin, int out_end, const SelectParams& sp,
                         float* disp, size_t disp_step_floats, SgmFusedWorkspace* ws, SelectScratch* scratch);
}  // namespace kestrel::stereo::detail
