#include "kestrel/stereo_depth/disparity.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <memory>
#include <mutex>
#include <thread>

#include "kernels.h"
#include "kestrel/common/error.h"

namespace kestrel::stereo {

using detail::Isa;

MatchMethod parse_method(const std::string& name) {
  if (name == "bm-sad") return MatchMethod::kBmSad;
  if (name == "bm-ssd") return MatchMethod::kBmSsd;
  if (name == "bm-ncc") return MatchMethod::kBmNcc;
  if (name == "sgm") return MatchMethod::kSgm;
  throw std::invalid_argument("unknown matching method '" + name + "' (bm-sad|bm-ssd|bm-ncc|sgm)");
}

std::string method_name(MatchMethod method) {
  switch (method) {
    case MatchMethod::kBmSad: return "bm-sad";
    case MatchMethod::kBmSsd: return "bm-ssd";
    case MatchMethod::kBmNcc: return "bm-ncc";
    default: return "sgm";
  }
}

SgmCost parse_sgm_cost(const std::string& name) {
  if (name == "census") return SgmCost::kCensus;
  if (name == "bt") return SgmCost::kBirchfieldTomasi;
  throw std::invalid_argument("unknown SGM cost '" + name + "' (census|bt)");
}

void DisparityOptions::validate() const {
  auto fail = [](const std::string& field, const std::string& msg) {
    throw std::invalid_argument("DisparityOptions." + field + ": " + msg);
  };
  if (min_disparity < 0) fail("min_disparity", "must be >= 0");
  const int range = max_disparity - min_disparity;
  if (range <= 0 || range % 16 != 0 || range > 256)
    fail("max_disparity", "max - min must be a positive multiple of 16, at most 256 (got " +
                              std::to_string(range) + ")");
  if (block_size < 3 || block_size > 31 || block_size % 2 == 0) fail("block_size", "must be odd in [3, 31]");
  if (prefilter_cap < 1 || prefilter_cap > 63) fail("prefilter_cap", "must be in [1, 63]");
  if (method == MatchMethod::kBmSad) {
    const int max_diff = prefilter ? 2 * prefilter_cap : 255;
    if (static_cast<long>(block_size) * block_size * max_diff > 65535)
      fail("block_size", "too large for 16-bit SAD sums (use the prefilter or a block <= 15)");
  }
  if (sgm_paths != 4 && sgm_paths != 8) fail("sgm_paths", "must be 4 or 8");
  if (p1 <= 0 || p2 <= p1 || p2 > 190) fail("p1/p2", "need 0 < p1 < p2 <= 190");
  if (uniqueness_ratio < -1 || uniqueness_ratio > 100) fail("uniqueness_ratio", "must be -1 (auto) or in [0, 100]");
  if (lr_max_diff < 0) fail("lr_max_diff", "must be >= 0");
  if (speckle_window < 0) fail("speckle_window", "must be >= 0");
  if (!(speckle_range >= 0.0f)) fail("speckle_range", "must be >= 0");
  if (threads < 1 || threads > 2) fail("threads", "must be 1 or 2");
}

std::string best_simd_path() { return detail::isa_name(detail::choose_isa(false)); }

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

cv::Mat to_gray(const cv::Mat& img, const char* which) {
  const std::string src = std::string(which) + " image";
  if (img.empty()) throw InputError(src, "data", "empty image");
  if (img.depth() != CV_8U) throw InputError(src, "encoding", "must be 8-bit");
  if (img.channels() == 1) return img.isContinuous() ? img : img.clone();
  cv::Mat gray;
  if (img.channels() == 3) {
    cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  } else if (img.channels() == 4) {
    cv::cvtColor(img, gray, cv::COLOR_BGRA2GRAY);
  } else {
    throw InputError(src, "encoding", "must have 1, 3 or 4 channels");
  }
  return gray;
}

// x-Sobel response clipped to [-cap, cap] and shifted to [0, 2 cap] (border replicated).
cv::Mat prefilter_xsobel(const cv::Mat& img, int cap) {
  const int W = img.cols, H = img.rows;
  cv::Mat out(H, W, CV_8U);
  for (int y = 0; y < H; ++y) {
    const uint8_t* a = img.ptr<uint8_t>(std::max(y - 1, 0));
    const uint8_t* b = img.ptr<uint8_t>(y);
    const uint8_t* c = img.ptr<uint8_t>(std::min(y + 1, H - 1));
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < W; ++x) {
      const int xm = std::max(x - 1, 0), xp = std::min(x + 1, W - 1);
      const int g = (a[xp] - a[xm]) + 2 * (b[xp] - b[xm]) + (c[xp] - c[xm]);
      o[x] = static_cast<uint8_t>(std::clamp(g, -cap, cap) + cap);
    }
  }
  return out;
}

// Each row reversed and zero padded: rrev(y, j) = img(y, W-1-j) for j < W.
cv::Mat reverse_rows(const cv::Mat& img, int pad) {
  cv::Mat out = cv::Mat::zeros(img.rows, img.cols + pad, CV_8U);
  cv::Mat head = out(cv::Rect(0, 0, img.cols, img.rows));
  cv::flip(img, head, 1);
  return out;
}

struct Band {
  int out_begin, out_end;  // rows written
  int work_begin, work_end;  // rows processed (SGM overlap)
};

template <typename Fn>
void run_bands(int rows, int threads, int overlap, Fn fn) {
  if (threads <= 1 || rows < 64) {
    fn(Band{0, rows, 0, rows});
    return;
  }
  const int mid = rows / 2;
  const Band a{0, mid, 0, std::min(rows, mid + overlap)};
  const Band b{mid, rows, std::max(0, mid - overlap), rows};
  std::thread t([&] { fn(b); });
  fn(a);
  t.join();
}

detail::SelectParams select_params(const DisparityOptions& o, int W, int margin) {
  detail::SelectParams p;
  p.W = W;
  p.D = o.max_disparity - o.min_disparity;
  p.min_d = o.min_disparity;
  p.margin = margin;
  p.x_begin = margin;
  p.x_end = W - margin;
  p.uniqueness = o.effective_uniqueness();
  p.subpixel = o.subpixel;
  p.lr_check = o.lr_check;
  p.lr_max_diff = o.lr_max_diff;
  if (o.method == MatchMethod::kBmSad) {
    p.max_cost = o.block_size * o.block_size * (o.prefilter ? 2 * o.prefilter_cap : 255);
  } else if (o.method == MatchMethod::kSgm) {
    p.max_cost = o.sgm_paths * 255;  // sum of 8-bit path costs
  }
  return p;
}

// ------------------------------------------------------------------ block matching
// accumulate(l, rrev, subtract, colsum) adds/removes one image row; slide(l_add, r_add, l_sub,
// r_sub, colsum) moves the window down by one row.
template <typename Sum, typename Accumulate, typename Slide>
void bm_band(const cv::Mat& L, const cv::Mat& Rrev, const DisparityOptions& o, Isa isa, const Band& band,
             Accumulate accumulate, Slide slide, cv::Mat* disp) {
  const int W = L.cols, H = L.rows, D = o.max_disparity - o.min_disparity, r = o.block_size / 2;
  const int y0 = std::max(band.out_begin, r), y1 = std::min(band.out_end, H - r);
  if (y0 >= y1) return;
  std::vector<Sum> colsum(static_cast<size_t>(W) * D, 0), box(static_cast<size_t>(W) * D, 0);
  detail::SelectScratch scratch;
  const detail::SelectParams sp = select_params(o, W, r);
  for (int yy = y0 - r; yy <= y0 + r; ++yy) accumulate(L.ptr<uint8_t>(yy), Rrev.ptr<uint8_t>(yy), false, colsum.data());
  for (int y = y0; y < y1; ++y) {
    if (y > y0)
      slide(L.ptr<uint8_t>(y + r), Rrev.ptr<uint8_t>(y + r), L.ptr<uint8_t>(y - r - 1), Rrev.ptr<uint8_t>(y - r - 1),
            colsum.data());
    detail::box_filter_row(colsum.data(), W, D, r, box.data(), isa);
    detail::select_row(box.data(), sp, disp->ptr<float>(y), &scratch, isa);
  }
}

// NCC (eq. 3.27) from box sums of L, L^2, R, R^2 and L*R; cost = 1 - NCC in [0, 2].
void ncc_band(const cv::Mat& L, const cv::Mat& R, const cv::Mat& Rrev, const DisparityOptions& o, Isa isa,
              const Band& band, cv::Mat* disp) {
  const int W = L.cols, H = L.rows, D = o.max_disparity - o.min_disparity, r = o.block_size / 2;
  const int y0 = std::max(band.out_begin, r), y1 = std::min(band.out_end, H - r);
  if (y0 >= y1) return;
  const double n = static_cast<double>(o.block_size) * o.block_size;
  cv::Mat il, il2, ir, ir2;
  cv::integral(L, il, il2, CV_64F, CV_64F);
  cv::integral(R, ir, ir2, CV_64F, CV_64F);
  auto box = [&](const cv::Mat& ii, int y, int x) {
    return ii.at<double>(y + r + 1, x + r + 1) - ii.at<double>(y - r, x + r + 1) - ii.at<double>(y + r + 1, x - r) +
           ii.at<double>(y - r, x - r);
  };
  std::vector<int32_t> colsum(static_cast<size_t>(W) * D, 0), prod(static_cast<size_t>(W) * D, 0);
  std::vector<float> cost(static_cast<size_t>(W) * D, 1.0f);
  std::vector<double> mean_r(W), sd_r(W);
  detail::SelectScratch scratch;
  const detail::SelectParams sp = select_params(o, W, r);
  auto accumulate = [&](int yy, int sign) {
    const uint8_t* l = L.ptr<uint8_t>(yy);
    const uint8_t* rr = Rrev.ptr<uint8_t>(yy);
    for (int x = 0; x < W; ++x) {
      const int lv = l[x] * sign;
      const uint8_t* rp = rr + (W - 1 - x + o.min_disparity);
      int32_t* cs = colsum.data() + static_cast<size_t>(x) * D;
      for (int k = 0; k < D; ++k) cs[k] += lv * rp[k];
    }
  };
  for (int yy = y0 - r; yy <= y0 + r; ++yy) accumulate(yy, 1);
  for (int y = y0; y < y1; ++y) {
    if (y > y0) {
      accumulate(y + r, 1);
      accumulate(y - r - 1, -1);
    }
    detail::box_filter_row(colsum.data(), W, D, r, prod.data(), isa);
    for (int x = r; x < W - r; ++x) {
      const double s = box(ir, y, x), s2 = box(ir2, y, x);
      mean_r[x] = s / n;
      sd_r[x] = std::sqrt(std::max(0.0, s2 - s * s / n));
    }
    for (int x = r; x < W - r; ++x) {
      const double sl = box(il, y, x), sl2 = box(il2, y, x);
      const double sd_l = std::sqrt(std::max(0.0, sl2 - sl * sl / n));
      float* c = cost.data() + static_cast<size_t>(x) * D;
      const int32_t* pr = prod.data() + static_cast<size_t>(x) * D;
      const int kmax = std::min(D - 1, x - r - o.min_disparity);
      for (int k = 0; k <= kmax; ++k) {
        const int xr = x - o.min_disparity - k;
        const double denom = sd_l * sd_r[xr];
        // Flat windows carry no correlation information: neutral cost, rejected by uniqueness.
        c[k] = denom < 1e-6 ? 1.0f : static_cast<float>(1.0 - (pr[k] - sl * mean_r[xr]) / denom);
      }
    }
    detail::select_row(cost.data(), sp, disp->ptr<float>(y), &scratch, isa);
  }
}

// ------------------------------------------------------------------ SGM
// Large per-band buffers, pooled process-wide so frames do not re-fault their pages.
struct Workspace {
  std::vector<uint8_t> bytes, bytes2;
  std::vector<uint16_t> words, row_sum;
  detail::SgmFusedWorkspace fused;
};
class WorkspaceLease {
 public:
  WorkspaceLease() {
    std::lock_guard<std::mutex> lock(mutex());
    auto& p = pool();
    if (p.empty()) {
      ws_ = std::make_unique<Workspace>();
    } else {
      ws_ = std::move(p.back());
      p.pop_back();
    }
  }
  ~WorkspaceLease() {
    std::lock_guard<std::mutex> lock(mutex());
    pool().push_back(std::move(ws_));
  }
  WorkspaceLease(const WorkspaceLease&) = delete;
  WorkspaceLease& operator=(const WorkspaceLease&) = delete;
  Workspace* operator->() { return ws_.get(); }

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  static std::vector<std::unique_ptr<Workspace>>& pool() {
    static std::vector<std::unique_ptr<Workspace>> p;
    return p;
  }
  std::unique_ptr<Workspace> ws_;
};

struct PathRow {
  // (W + 2) slots of `stride` bytes; slot 0 and W+1 are the "outside" predecessors (zero costs).
  int stride = 0, D = 0;
  std::vector<uint8_t> data;
  std::vector<uint8_t> mins;
  void init(int W, int D_) {
    D = D_;
    stride = D + 32;
    data.assign(static_cast<size_t>(W + 2) * stride, 0);
    for (int s = 0; s < W + 2; ++s) {
      data[static_cast<size_t>(s) * stride + 15] = 255;
      data[static_cast<size_t>(s) * stride + 16 + D] = 255;
    }
    mins.assign(W + 2, 0);
  }
  uint8_t* slot(int x) { return data.data() + static_cast<size_t>(x + 1) * stride + 16; }
  uint8_t& min(int x) { return mins[x + 1]; }
};

class SgmCostSource {
 public:
  SgmCostSource(const cv::Mat& L, const cv::Mat& R, const DisparityOptions& o, Isa isa) : o_(o), isa_(isa) {
    W_ = L.cols;
    D_ = o.max_disparity - o.min_disparity;
    const int pad = o.max_disparity + 32;
    if (o.sgm_cost == SgmCost::kCensus) {
      for (int p = 0; p < 4; ++p) {
        lp_[p].create(L.rows, W_, CV_8U);
        rp_[p].create(L.rows, W_, CV_8U);
      }
      uint8_t* lpl[4] = {lp_[0].data, lp_[1].data, lp_[2].data, lp_[3].data};
      uint8_t* rpl[4] = {rp_[0].data, rp_[1].data, rp_[2].data, rp_[3].data};
      detail::census_cs9x7(L.data, W_, L.rows, static_cast<int>(L.step), lpl, isa);
      detail::census_cs9x7(R.data, W_, R.rows, static_cast<int>(R.step), rpl, isa);
      for (int p = 0; p < 4; ++p) rp_[p] = reverse_rows(rp_[p], pad);
    } else {
      lf_ = prefilter_xsobel(L, o.prefilter_cap);
      const cv::Mat rf = prefilter_xsobel(R, o.prefilter_cap);
      lmin_.create(L.rows, W_, CV_8U);
      lmax_.create(L.rows, W_, CV_8U);
      cv::Mat rmin(L.rows, W_, CV_8U), rmax(L.rows, W_, CV_8U);
      half_pixel_range(lf_, &lmin_, &lmax_);
      half_pixel_range(rf, &rmin, &rmax);
      rrev_ = reverse_rows(rf, pad);
      rmin_ = reverse_rows(rmin, pad);
      rmax_ = reverse_rows(rmax, pad);
    }
  }

  bool census() const { return o_.sgm_cost == SgmCost::kCensus; }
  void planes(int y, const uint8_t* l[4], const uint8_t* r[4]) const {
    for (int p = 0; p < 4; ++p) {
      l[p] = lp_[p].ptr(y);
      r[p] = rp_[p].ptr(y);
    }
  }

  void row(int y, uint8_t* cost) const {
    if (o_.sgm_cost == SgmCost::kCensus) {
      const uint8_t* l[4] = {lp_[0].ptr(y), lp_[1].ptr(y), lp_[2].ptr(y), lp_[3].ptr(y)};
      const uint8_t* r[4] = {rp_[0].ptr(y), rp_[1].ptr(y), rp_[2].ptr(y), rp_[3].ptr(y)};
      detail::census_cost_row(l, r, W_, D_, o_.min_disparity, cost, isa_);
    } else {
      detail::bt_cost_row(lf_.ptr(y), lmin_.ptr(y), lmax_.ptr(y), rrev_.ptr(y), rmin_.ptr(y), rmax_.ptr(y), W_, D_,
                          o_.min_disparity, cost, isa_);
    }
  }

 private:
  static void half_pixel_range(const cv::Mat& img, cv::Mat* mn, cv::Mat* mx) {
    const int W = img.cols;
    for (int y = 0; y < img.rows; ++y) {
      const uint8_t* s = img.ptr<uint8_t>(y);
      uint8_t* a = mn->ptr<uint8_t>(y);
      uint8_t* b = mx->ptr<uint8_t>(y);
      for (int x = 0; x < W; ++x) {
        const int c = s[x];
        const int l = (c + s[std::max(x - 1, 0)]) / 2, r = (c + s[std::min(x + 1, W - 1)]) / 2;
        a[x] = static_cast<uint8_t>(std::min({c, l, r}));
        b[x] = static_cast<uint8_t>(std::max({c, l, r}));
      }
    }
  }

  const DisparityOptions& o_;
  Isa isa_;
  int W_ = 0, D_ = 0;
  cv::Mat lp_[4], rp_[4];
  cv::Mat lf_, lmin_, lmax_, rrev_, rmin_, rmax_;
};

detail::PathRowArgs path_args(const uint8_t* cost, int W, int D, const DisparityOptions& o, int dx, PathRow* prev,
                              PathRow* cur) {
  detail::PathRowArgs a;
  a.cost = cost;
  a.W = W;
  a.D = D;
  a.stride = prev->stride;
  a.dx = dx;
  a.P1 = o.p1;
  a.P2 = o.p2;
  a.prev = prev->data.data();
  a.prev_min = prev->mins.data();
  a.cur = cur->data.data();
  a.cur_min = cur->mins.data();
  return a;
}

// Two sweeps over the band. Pass 1 (top to bottom) runs the downward paths and stores their
// result: for 4 paths the vertical path's 8-bit costs, for 8 paths the 16-bit sum of the three
// downward paths. Pass 2 (bottom to top) runs the upward paths and both horizontal paths on a
// row-local 16-bit sum and selects the row's disparities.
void sgm_band(const SgmCostSource& src, int W, const DisparityOptions& o, Isa isa, const Band& band, cv::Mat* disp) {
  const int D = o.max_disparity - o.min_disparity;
  const int rows = band.work_end - band.work_begin;
  const size_t row_elems = static_cast<size_t>(W) * D;
  const bool diag = o.sgm_paths == 8;
  // Reused between calls: avoids page-faulting tens of MB per frame.
  WorkspaceLease ws;
  if (isa == Isa::kAvx2) {
    detail::SgmFusedCost fc;
    fc.census = src.census();
    fc.census_invalid = 31;
    fc.planes = [&](int y, const uint8_t* l[4], const uint8_t* r[4]) { src.planes(y, l, r); };
    fc.row = [&](int y, uint8_t* c) { src.row(y, c); };
    detail::SelectScratch scratch;
    if (detail::sgm_band_fused_avx2(fc, W, D, o.min_disparity, o.p1, o.p2, o.sgm_paths == 8, band.work_begin,
                                    band.work_end, band.out_begin, band.out_end, select_params(o, W, 0),
                                    disp->ptr<float>(0), disp->step1(), &ws->fused, &scratch))
      return;
  }
  std::vector<uint8_t>& cost = ws->bytes;
  std::vector<uint8_t>& down8 = ws->bytes2;
  std::vector<uint16_t>& down16 = ws->words;
  std::vector<uint16_t>& sum = ws->row_sum;
  if (cost.size() < row_elems * rows) cost.resize(row_elems * rows);
  if (diag && down16.size() < row_elems * rows) down16.resize(row_elems * rows);
  if (!diag && down8.size() < row_elems * rows) down8.resize(row_elems * rows);
  if (sum.size() < row_elems) sum.resize(row_elems);
  const int ndir = diag ? 3 : 1;
  const int dir_dx[3] = {0, 1, -1};
  PathRow prev[3], cur[3];
  for (int i = 0; i < ndir; ++i) {
    prev[i].init(W, D);
    cur[i].init(W, D);
  }
  for (int y = band.work_begin; y < band.work_end; ++y) {
    const size_t off = row_elems * (y - band.work_begin);
    uint8_t* c = cost.data() + off;
    src.row(y, c);
    for (int i = 0; i < ndir; ++i) {
      detail::PathRowArgs a = path_args(c, W, D, o, dir_dx[i], &prev[i], &cur[i]);
      a.sum = diag ? down16.data() + off : nullptr;
      a.sum_init = i == 0;
      a.out8 = diag ? nullptr : down8.data() + off;
      detail::sgm_path_row(a, isa);
      std::swap(prev[i], cur[i]);
    }
  }
  for (int i = 0; i < ndir; ++i) {
    prev[i].init(W, D);
    cur[i].init(W, D);
  }
  PathRow horiz;
  horiz.init(2, D);  // slot index 0 = outside, 1/2 ping-pong
  detail::SelectScratch scratch;
  const detail::SelectParams sp = select_params(o, W, 0);
  for (int y = band.work_end - 1; y >= band.work_begin; --y) {
    const size_t off = row_elems * (y - band.work_begin);
    const uint8_t* c = cost.data() + off;
    if (diag) std::copy_n(down16.data() + off, row_elems, sum.data());
    for (int i = 0; i < ndir; ++i) {
      detail::PathRowArgs a = path_args(c, W, D, o, dir_dx[i], &prev[i], &cur[i]);
      a.sum = sum.data();
      a.sum_init = !diag && i == 0;
      detail::sgm_path_row(a, isa);
      std::swap(prev[i], cur[i]);
    }
    if (!diag) detail::add_u8_to_u16(down8.data() + off, sum.data(), row_elems, isa);
    for (int dx : {-1, 1}) {
      detail::PathRowArgs a = path_args(c, W, D, o, dx, &horiz, &horiz);
      a.horizontal = true;
      a.sum = sum.data();
      detail::sgm_path_row(a, isa);
    }
    if (y >= band.out_begin && y < band.out_end)
      detail::select_row(sum.data(), sp, disp->ptr<float>(y), &scratch, isa);
  }
}

}  // namespace

DisparityMatcher::DisparityMatcher(const DisparityOptions& options) : options_(options) { options_.validate(); }

std::string DisparityMatcher::simd_path() const {
  const Isa isa = detail::choose_isa(options_.force_scalar);
  if (isa == Isa::kScalar) return "scalar";
  if (options_.method == MatchMethod::kBmNcc) return "scalar";  // NCC kernels are scalar (float)
  if (options_.method == MatchMethod::kSgm && options_.sgm_cost == SgmCost::kCensus) return detail::isa_name(isa);
  if (options_.method == MatchMethod::kSgm) return isa == Isa::kAvx2 ? "avx2(path)+sse2(cost)" : "sse2";
  if (options_.method == MatchMethod::kBmSad && isa == Isa::kAvx2) return "avx2";
  return "sse2";
}

cv::Mat DisparityMatcher::compute(const cv::Mat& left_in, const cv::Mat& right_in) const {
  const DisparityOptions& o = options_;
  const cv::Mat L = to_gray(left_in, "left"), R = to_gray(right_in, "right");
  if (L.size() != R.size())
    throw InputError("right image", "size", "differs from the left image (" + std::to_string(L.cols) + "x" +
                                                std::to_string(L.rows) + " vs " + std::to_string(R.cols) + "x" +
                                                std::to_string(R.rows) + ")");
  if (L.cols < std::max(16, o.block_size) || L.rows < std::max(16, o.block_size))
    throw InputError("left image", "size", "too small for stereo matching");
  const Isa isa = detail::choose_isa(o.force_scalar);
  cv::Mat disp(L.size(), CV_32F, cv::Scalar(kNaN));
  const int W = L.cols, D = o.max_disparity - o.min_disparity, pad = o.max_disparity + 32;
  switch (o.method) {
    case MatchMethod::kBmSad:
    case MatchMethod::kBmSsd: {
      const cv::Mat Lf = o.prefilter ? prefilter_xsobel(L, o.prefilter_cap) : L;
      const cv::Mat Rf = o.prefilter ? prefilter_xsobel(R, o.prefilter_cap) : R;
      const cv::Mat Rrev = reverse_rows(Rf, pad);
      run_bands(L.rows, o.threads, 0, [&](const Band& b) {
        if (o.method == MatchMethod::kBmSad) {
          bm_band<uint16_t>(
              Lf, Rrev, o, isa, b,
              [&](const uint8_t* l, const uint8_t* r, bool sub, uint16_t* cs) {
                detail::accumulate_absdiff(l, r, W, D, o.min_disparity, sub, cs, isa);
              },
              [&](const uint8_t* la, const uint8_t* ra, const uint8_t* ls, const uint8_t* rs, uint16_t* cs) {
                detail::update_absdiff(la, ra, ls, rs, W, D, o.min_disparity, cs, isa);
              },
              &disp);
        } else {
          auto acc = [&](const uint8_t* l, const uint8_t* r, bool sub, int32_t* cs) {
            detail::accumulate_sqdiff(l, r, W, D, o.min_disparity, sub, cs, isa);
          };
          bm_band<int32_t>(
              Lf, Rrev, o, isa, b, acc,
              [&](const uint8_t* la, const uint8_t* ra, const uint8_t* ls, const uint8_t* rs, int32_t* cs) {
                acc(la, ra, false, cs);
                acc(ls, rs, true, cs);
              },
              &disp);
        }
      });
      break;
    }
    case MatchMethod::kBmNcc: {
      const cv::Mat Rrev = reverse_rows(R, pad);
      run_bands(L.rows, o.threads, 0, [&](const Band& b) { ncc_band(L, R, Rrev, o, isa, b, &disp); });
      break;
    }
    case MatchMethod::kSgm: {
      const SgmCostSource src(L, R, o, isa);
      run_bands(L.rows, o.threads, 48, [&](const Band& b) { sgm_band(src, W, o, isa, b, &disp); });
      break;
    }
  }
  if (o.speckle_window > 0) filter_speckles(&disp, o.speckle_window, o.speckle_range);
  return disp;
}

void filter_speckles(cv::Mat* disparity, int max_size, float max_diff) {
  CV_Assert(disparity->type() == CV_32F);
  const int W = disparity->cols, H = disparity->rows, PW = W + 2;
  // A NaN frame around a copy of the map ends every region at the border without bounds checks
  // or index divisions in the flood fill. Reused buffers: no per-frame page faults.
  thread_local std::vector<float> pd;
  thread_local std::vector<int32_t> label, stack, region;
  pd.assign(static_cast<size_t>(PW) * (H + 2), kNaN);
  for (int y = 0; y < H; ++y)
    std::copy_n(disparity->ptr<float>(y), W, pd.data() + static_cast<size_t>(y + 1) * PW + 1);
  label.assign(pd.size(), 0);
  const float* d = pd.data();
  int next = 0;
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      const int start = (y + 1) * PW + x + 1;
      if (label[start] || std::isnan(d[start])) continue;
      ++next;
      stack.assign(1, start);
      region.clear();
      label[start] = next;
      while (!stack.empty()) {
        const int i = stack.back();
        stack.pop_back();
        region.push_back(i);
        for (int j : {i - 1, i + 1, i - PW, i + PW}) {
          if (label[j] || std::isnan(d[j]) || std::fabs(d[j] - d[i]) > max_diff) continue;
          label[j] = next;
          stack.push_back(j);
        }
      }
      if (static_cast<int>(region.size()) < max_size)
        for (int i : region) disparity->at<float>(i / PW - 1, i % PW - 1) = kNaN;
    }
  }
}

}  // namespace kestrel::stereo
