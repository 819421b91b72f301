// Kestrel's SURF implementation (see surf.h for the algorithm summary and units).
#include "kestrel/features/surf.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <map>
#include <string>
#include <thread>

#include "kestrel/common/error.h"

namespace kestrel::features {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

constexpr double kPi = 3.14159265358979323846;

/// Round to nearest without a libm call (std::lround is not inlined without -ffast-math).
inline int round_int(float v) { return int(v + (v >= 0.f ? 0.5f : -0.5f)); }

/// atan2 in [0, 2pi) with |error| < 2e-5 rad (odd polynomial for atan on [0, 1]); only used
/// to put Haar responses into 0.15 rad orientation bins, where that error is irrelevant.
inline float fast_angle(float y, float x) {
  const float ax = std::fabs(x), ay = std::fabs(y);
  const float mx = std::max(ax, ay), mn = std::min(ax, ay);
  if (mx == 0.f) return 0.f;
  const float a = mn / mx, s = a * a;
  float r = a * (0.9998660f + s * (-0.3302995f + s * (0.1801410f + s * (-0.0851330f + s * 0.0208351f))));
  if (ay > ax) r = 1.57079637f - r;
  if (x < 0) r = 3.14159274f - r;
  if (y < 0) r = 6.28318548f - r;
  return r >= 6.28318548f ? 0.f : r;
}

/// Integral image access. I(r, c) = sum of pixels in rows [0, r) and cols [0, c).
struct Integral {
  const int32_t* data = nullptr;
  int stride = 0;  // elements per row (= cols + 1)
  int rows = 0;    // image rows
  int cols = 0;    // image cols

  /// Sum over rows [r, r + h) x cols [c, c + w), clamped to the image.
  int box(int r, int c, int h, int w) const {
    const int r0 = std::clamp(r, 0, rows), r1 = std::clamp(r + h, 0, rows);
    const int c0 = std::clamp(c, 0, cols), c1 = std::clamp(c + w, 0, cols);
    return data[r1 * stride + c1] - data[r0 * stride + c1] - data[r1 * stride + c0] + data[r0 * stride + c0];
  }
  /// Same without clamping (caller guarantees the box lies inside the image).
  int box_unchecked(int r, int c, int h, int w) const {
    const int32_t* p0 = data + r * stride + c;
    const int32_t* p1 = p0 + h * stride;
    return p1[w] - p0[w] - p1[0] + p0[0];
  }
  /// Haar responses of half-size h centred at integral pointer `mid` (h rows above and below
  /// stay inside the image).
  void haar_inside(const int32_t* mid, int h, float* dx, float* dy) const {
    const int32_t* top = mid - h * stride;
    const int32_t* bot = mid + h * stride;
    const int tl = top[-h], tm = top[0], tr = top[h];
    const int ml = mid[-h], mr = mid[h];
    const int bl = bot[-h], bm = bot[0], br = bot[h];
    // right = br - tr - bm + tm, left = bm - tm - bl + tl
    *dx = float((br - tr - bm + tm) - (bm - tm - bl + tl));
    // bottom = br - mr - bl + ml, top = mr - tr - ml + tl
    *dy = float((br - mr - bl + ml) - (mr - tr - ml + tl));
  }
  /// Haar wavelet responses of side `size` (even) centred at (x, y): dx = right half - left
  /// half, dy = bottom half - top half. Eight integral lookups serve both (4 outer corners +
  /// 4 edge midpoints).
  void haar(int x, int y, int size, bool inside, float* dx, float* dy) const {
    const int h = size / 2;
    if (inside) {
      haar_inside(data + y * stride + x, h, dx, dy);
    } else {
      *dx = float(box(y - h, x, size, h) - box(y - h, x - h, size, h));
      *dy = float(box(y, x - h, h, size) - box(y - h, x - h, h, size));
    }
  }
};

/// One Hessian response map for box filter size `filter`, sampled every `step` px.
struct ResponseLayer {
  int filter = 9;
  int step = 2;
  int width = 0, height = 0;
  std::vector<float> response;
  std::vector<uint8_t> laplacian;  // 1 when Dxx + Dyy >= 0
};

/// Integral-image offsets (relative to the sample's integral pointer) of the four corners of
/// each of the eight boxes of the Dxx, Dyy and Dxy filters of size L (Bay et al. Fig. 1).
struct HessianBoxes {
  std::array<int, 4> xx_outer, xx_inner, yy_outer, yy_inner, xy_tr, xy_bl, xy_tl, xy_br;
  HessianBoxes(int L, int s) {
    const int l = L / 3, b = (L - 1) / 2;
    auto corners = [s](int dr, int dc, int h, int w) {
      const int o00 = dr * s + dc;
      return std::array<int, 4>{o00, o00 + w, o00 + h * s, o00 + h * s + w};
    };
    xx_outer = corners(-l + 1, -b, 2 * l - 1, L);
    xx_inner = corners(-l + 1, -l / 2, 2 * l - 1, l);
    yy_outer = corners(-b, -l + 1, L, 2 * l - 1);
    yy_inner = corners(-l / 2, -l + 1, l, 2 * l - 1);
    xy_tr = corners(-l, 1, l, l);
    xy_bl = corners(1, -l, l, l);
    xy_tl = corners(-l, -l, l, l);
    xy_br = corners(1, 1, l, l);
  }
};

inline int box_sum(const int32_t* p, const std::array<int, 4>& o) { return p[o[3]] - p[o[1]] - p[o[2]] + p[o[0]]; }

/// Hessian determinant and trace (Dxx + Dyy) at n consecutive pixels starting at integral
/// pointer p. Unit stride with the offsets hoisted into locals, so the compiler vectorises it
/// (SSE2 in the baseline build, AVX2 in the clone below). No FMA is enabled in either build,
/// so both give bit-identical results to the per-sample reference in compute_layer_reference.
__attribute__((always_inline)) inline void hessian_row_body(const int32_t* __restrict p, int n,
                                                            const HessianBoxes& o, float norm,
                                                            float* __restrict det, float* __restrict trace) {
  const int a0 = o.xx_outer[0], a1 = o.xx_outer[1], a2 = o.xx_outer[2], a3 = o.xx_outer[3];
  const int b0 = o.xx_inner[0], b1 = o.xx_inner[1], b2 = o.xx_inner[2], b3 = o.xx_inner[3];
  const int c0 = o.yy_outer[0], c1 = o.yy_outer[1], c2 = o.yy_outer[2], c3 = o.yy_outer[3];
  const int d0 = o.yy_inner[0], d1 = o.yy_inner[1], d2 = o.yy_inner[2], d3 = o.yy_inner[3];
  const int e0 = o.xy_tr[0], e1 = o.xy_tr[1], e2 = o.xy_tr[2], e3 = o.xy_tr[3];
  const int f0 = o.xy_bl[0], f1 = o.xy_bl[1], f2 = o.xy_bl[2], f3 = o.xy_bl[3];
  const int g0 = o.xy_tl[0], g1 = o.xy_tl[1], g2 = o.xy_tl[2], g3 = o.xy_tl[3];
  const int h0 = o.xy_br[0], h1 = o.xy_br[1], h2 = o.xy_br[2], h3 = o.xy_br[3];
  for (int k = 0; k < n; ++k) {
    const int32_t* q = p + k;
    const int sxx = (q[a3] - q[a1] - q[a2] + q[a0]) - 3 * (q[b3] - q[b1] - q[b2] + q[b0]);
    const int syy = (q[c3] - q[c1] - q[c2] + q[c0]) - 3 * (q[d3] - q[d1] - q[d2] + q[d0]);
    const int sxy = (q[e3] - q[e1] - q[e2] + q[e0]) + (q[f3] - q[f1] - q[f2] + q[f0]) -
                    (q[g3] - q[g1] - q[g2] + q[g0]) - (q[h3] - q[h1] - q[h2] + q[h0]);
    const float dxx = float(sxx) * norm, dyy = float(syy) * norm, dxy = float(sxy) * norm;
    det[k] = dxx * dyy - 0.81f * dxy * dxy;
    trace[k] = dxx + dyy;
  }
}

using HessianRowFn = void (*)(const int32_t*, int, const HessianBoxes&, float, float*, float*);
void hessian_row_baseline(const int32_t* p, int n, const HessianBoxes& o, float norm, float* det, float* trace) {
  hessian_row_body(p, n, o, norm, det, trace);
}
#if defined(__x86_64__) || defined(__i386__)
__attribute__((target("avx2"))) void hessian_row_avx2(const int32_t* p, int n, const HessianBoxes& o, float norm,
                                                      float* det, float* trace) {
  hessian_row_body(p, n, o, norm, det, trace);
}
#endif

/// The response kernel in use: "avx2" / "sse2" / "generic" row kernels, or "scalar" = the
/// per-sample reference loop (the benchmark baseline; KESTREL_SIMD=scalar selects it).
struct ResponseKernel {
  HessianRowFn row = nullptr;  // null = reference loop
  const char* name = "scalar";
  static ResponseKernel best(bool honour_env) {
    ResponseKernel k;
    const char* env = std::getenv("KESTREL_SIMD");
    if (honour_env && env && std::string(env) == "scalar") return k;
#if defined(__x86_64__) || defined(__i386__)
    if (__builtin_cpu_supports("avx2")) return {hessian_row_avx2, "avx2"};
#endif
#if defined(__SSE2__)
    return {hessian_row_baseline, "sse2"};
#else
    return {hessian_row_baseline, "generic"};
#endif
  }
};
ResponseKernel& response_kernel() {
  static ResponseKernel k = ResponseKernel::best(true);
  return k;
}

/// A response layer read on a coarser grid of step st (a multiple of the layer's step).
struct LayerView {
  const float* response;
  const uint8_t* laplacian;
  int width, ratio;
  LayerView(const ResponseLayer& l, int st)
      : response(l.response.data()), laplacian(l.laplacian.data()), width(l.width), ratio(st / l.step) {}
  size_t index(int r, int c) const { return size_t(r * ratio) * size_t(width) + size_t(c * ratio); }
  float at(int r, int c) const { return response[index(r, c)]; }
  int laplacian_at(int r, int c) const { return laplacian[index(r, c)]; }
};

void compute_layer_reference(const Integral& I, const HessianBoxes& o, float norm, ResponseLayer& layer) {
  const int b = (layer.filter - 1) / 2, step = layer.step, s = I.stride;
  for (int iy = 0; iy < layer.height; ++iy) {
    const int r = iy * step;
    if (r < b || r + b + 1 > I.rows) continue;
    float* out = &layer.response[size_t(iy) * layer.width];
    uint8_t* lap = &layer.laplacian[size_t(iy) * layer.width];
    for (int ix = (b + step - 1) / step; ix < layer.width; ++ix) {
      const int c = ix * step;
      if (c + b + 1 > I.cols) break;
      const int32_t* p = I.data + r * s + c;
      const float dxx = float(box_sum(p, o.xx_outer) - 3 * box_sum(p, o.xx_inner)) * norm;
      const float dyy = float(box_sum(p, o.yy_outer) - 3 * box_sum(p, o.yy_inner)) * norm;
      const float dxy = float(box_sum(p, o.xy_tr) + box_sum(p, o.xy_bl) - box_sum(p, o.xy_tl) - box_sum(p, o.xy_br)) * norm;
      out[ix] = dxx * dyy - 0.81f * dxy * dxy;
      lap[ix] = (dxx + dyy) >= 0.f ? 1 : 0;
    }
  }
}

void compute_layer(const Integral& I, ResponseLayer& layer) {
  const int L = layer.filter, b = (L - 1) / 2, step = layer.step;
  layer.width = I.cols / step;
  layer.height = I.rows / step;
  layer.response.assign(size_t(layer.width) * layer.height, 0.f);
  layer.laplacian.assign(size_t(layer.width) * layer.height, 0);
  const float norm = 1.f / (255.f * float(L) * float(L));
  const HessianBoxes o(L, I.stride);
  const HessianRowFn row = response_kernel().row;
  // The row kernel evaluates every pixel of a row; for step 2 that is twice the samples but
  // unit-stride and vectorised, which wins. Coarser layers are cheap and keep the reference loop.
  if (!row || step > 2) {
    compute_layer_reference(I, o, norm, layer);
    return;
  }
  const int ix_begin = (b + step - 1) / step;
  const int ix_end = std::min(layer.width, (I.cols - b - 1) / step + 1);  // c + b + 1 <= cols
  if (ix_end <= ix_begin) return;
  const int c_begin = ix_begin * step, n = (ix_end - 1) * step - c_begin + 1;
  std::vector<float> det(static_cast<size_t>(n)), trace(static_cast<size_t>(n));
  for (int iy = 0; iy < layer.height; ++iy) {
    const int r = iy * step;
    if (r < b || r + b + 1 > I.rows) continue;
    row(I.data + r * I.stride + c_begin, n, o, norm, det.data(), trace.data());
    float* out = &layer.response[size_t(iy) * layer.width];
    uint8_t* lap = &layer.laplacian[size_t(iy) * layer.width];
    for (int ix = ix_begin; ix < ix_end; ++ix) {
      const int k = ix * step - c_begin;
      out[ix] = det[size_t(k)];
      lap[ix] = trace[size_t(k)] >= 0.f ? 1 : 0;
    }
  }
}

/// Gaussian weights precomputed once: orientation (109 samples, sigma 2 in units of s) and
/// the 20 x 20 descriptor grid (sigma 3.3).
struct Tables {
  struct Sample { int i, j; float w; };
  std::vector<Sample> orientation;
  std::array<float, 400> descriptor{};
  Tables() {
    for (int i = -6; i <= 6; ++i)
      for (int j = -6; j <= 6; ++j)
        if (i * i + j * j < 36)
          orientation.push_back({i, j, float(std::exp(-(i * i + j * j) / (2.0 * 2.0 * 2.0)))});
    for (int i = 0; i < 20; ++i)
      for (int j = 0; j < 20; ++j) {
        const double u = i - 9.5, v = j - 9.5;
        descriptor[i * 20 + j] = float(std::exp(-(u * u + v * v) / (2.0 * 3.3 * 3.3)));
      }
  }
};
const Tables& tables() {
  static const Tables t;
  return t;
}

float dominant_orientation(const Integral& I, const cv::KeyPoint& kp) {
  const float s = kp.size * 1.2f / 9.f;
  const int haar = std::max(2, 2 * int(std::lround(2.f * s)));  // ~4s, even
  const int cx = int(std::lround(kp.pt.x)), cy = int(std::lround(kp.pt.y));
  const int reach = int(std::ceil(6 * s)) + haar / 2 + 1;
  const bool inside = cx - reach >= 0 && cy - reach >= 0 && cx + reach < I.cols && cy + reach < I.rows;
  const auto& samples = tables().orientation;
  std::array<float, 109> rx{}, ry{}, ang{};
  const size_t n = samples.size();
  for (size_t k = 0; k < n; ++k) {
    const int x = round_int(kp.pt.x + samples[k].i * s);
    const int y = round_int(kp.pt.y + samples[k].j * s);
    float dx, dy;
    I.haar(x, y, haar, inside, &dx, &dy);
    rx[k] = samples[k].w * dx;
    ry[k] = samples[k].w * dy;
    ang[k] = fast_angle(ry[k], rx[k]);
  }
  // Sliding window of pi/3: with 42 angular bins of 2pi/42 (~0.15 rad, the usual step) a
  // window is exactly 7 consecutive bins, so each window sum is 7 additions, not a pass over
  // all samples.
  constexpr int kBins = 42, kWindow = 7;
  std::array<float, kBins> bx{}, by{};
  for (size_t k = 0; k < n; ++k) {
    const int bin = std::min(kBins - 1, int(ang[k] * float(kBins / (2 * kPi))));
    bx[bin] += rx[k];
    by[bin] += ry[k];
  }
  float best = -1.f, best_angle = 0.f;
  for (int b0 = 0; b0 < kBins; ++b0) {
    float sx = 0, sy = 0;
    for (int w = 0; w < kWindow; ++w) {
      sx += bx[(b0 + w) % kBins];
      sy += by[(b0 + w) % kBins];
    }
    const float m = sx * sx + sy * sy;
    if (m > best) {
      best = m;
      best_angle = std::atan2(sy, sx);
    }
  }
  if (best_angle < 0) best_angle += float(2 * kPi);
  return best_angle;
}

/// Adds one Haar sample (rx, ry along the keypoint axes) to its subregion's sums.
inline void accumulate(float* bin, float rx, float ry, bool extended) {
  if (!extended) {
    bin[0] += rx;
    bin[1] += std::fabs(rx);
    bin[2] += ry;
    bin[3] += std::fabs(ry);
  } else {
    if (ry >= 0) { bin[0] += rx; bin[1] += std::fabs(rx); } else { bin[2] += rx; bin[3] += std::fabs(rx); }
    if (rx >= 0) { bin[4] += ry; bin[5] += std::fabs(ry); } else { bin[6] += ry; bin[7] += std::fabs(ry); }
  }
}

void describe(const Integral& I, const cv::KeyPoint& kp, bool extended, float* out) {
  const float s = kp.size * 1.2f / 9.f;
  const float theta = kp.angle * float(kPi / 180.0);
  const float co = std::cos(theta), si = std::sin(theta);
  const int haar = std::max(2, 2 * int(std::lround(s)));  // ~2s, even
  const int reach = int(std::ceil(10 * s * 1.4143f)) + haar / 2 + 2;
  const int cx = int(std::lround(kp.pt.x)), cy = int(std::lround(kp.pt.y));
  const bool inside = cx - reach >= 0 && cy - reach >= 0 && cx + reach < I.cols && cy + reach < I.rows;
  const auto& w = tables().descriptor;
  const int dims = extended ? 8 : 4;
  std::fill(out, out + 16 * dims, 0.f);
  if (theta == 0.f && inside) {
    // Upright (U-SURF) keypoints: the grid is axis-aligned, so its columns and rows are
    // rounded once and the wavelets index the integral rows directly. Same samples and the
    // same summation order as the general loop with cos = 1, sin = 0: identical descriptors.
    std::array<int, 20> xs;
    std::array<const int32_t*, 20> rows;
    for (int k = 0; k < 20; ++k) {
      xs[k] = round_int(kp.pt.x + (k - 9.5f) * s);
      rows[k] = I.data + round_int(kp.pt.y + (k - 9.5f) * s) * I.stride;
    }
    for (int i = 0; i < 20; ++i)
      for (int j = 0; j < 20; ++j) {
        float dx, dy;
        I.haar_inside(rows[j] + xs[i], haar / 2, &dx, &dy);
        const float g = w[i * 20 + j];
        accumulate(out + ((j / 5) * 4 + (i / 5)) * dims, g * dx, g * dy, extended);
      }
  } else {
    for (int i = 0; i < 20; ++i) {    // along the keypoint's x axis
      const float u = (i - 9.5f) * s;
      for (int j = 0; j < 20; ++j) {  // along the keypoint's y axis
        const float v = (j - 9.5f) * s;
        const int x = round_int(kp.pt.x + u * co - v * si);
        const int y = round_int(kp.pt.y + u * si + v * co);
        float dx, dy;
        I.haar(x, y, haar, inside, &dx, &dy);
        const float g = w[i * 20 + j];
        accumulate(out + ((j / 5) * 4 + (i / 5)) * dims, g * (dx * co + dy * si), g * (-dx * si + dy * co),
                   extended);
      }
    }
  }
  double norm = 0;
  for (int k = 0; k < 16 * dims; ++k) norm += double(out[k]) * out[k];
  const float inv = norm > 0 ? float(1.0 / std::sqrt(norm)) : 0.f;
  for (int k = 0; k < 16 * dims; ++k) out[k] *= inv;
}

/// Runs fn(begin, end) over [0, n) in `threads` (1 or 2) threads.
template <typename Fn>
void parallel_range(size_t n, int threads, Fn fn) {
  if (threads <= 1 || n < 64) {
    fn(size_t(0), n);
    return;
  }
  const size_t half = n / 2;
  std::thread worker([&] { fn(half, n); });
  fn(size_t(0), half);
  worker.join();
}

}  // namespace

Surf::Surf(SurfOptions options) : options_(options) {
  if (!(options_.hessian_threshold >= 0) || options_.octaves < 1 || options_.octaves > 6 ||
      options_.intervals < 3 || options_.intervals > 8 || options_.initial_step < 1 ||
      options_.initial_step > 8 || options_.threads < 1)
    throw std::invalid_argument("SurfOptions: hessian_threshold >= 0, octaves 1..6, intervals 3..8, "
                                "initial_step 1..8, threads >= 1 required");
}

void Surf::set_hessian_threshold(double threshold) {
  if (!(threshold >= 0)) throw std::invalid_argument("Surf::set_hessian_threshold: threshold must be >= 0");
  options_.hessian_threshold = threshold;
}

void Surf::prepare(const cv::Mat& gray) {
  if (gray.empty()) throw InputError("image", "pixels", "empty image");
  if (gray.type() != CV_8UC1) throw InputError("image", "type", "SURF needs an 8-bit single-channel image");
  const auto t0 = Clock::now();
  cv::integral(gray, integral_, CV_32S);
  rows_ = gray.rows;
  cols_ = gray.cols;
  timings_ = {};
  timings_.integral_ms = ms_since(t0);
}

std::vector<cv::KeyPoint> Surf::detect_prepared() {
  const Integral I{integral_.ptr<int32_t>(), int(integral_.step1()), rows_, cols_};
  const int O = options_.octaves, N = options_.intervals;
  // Distinct filter sizes; a size shared between octaves is computed once at the finest step.
  std::map<int, ResponseLayer> layers;
  std::vector<std::vector<int>> octave_filters(O);
  for (int o = 0; o < O; ++o) {
    for (int i = 0; i < N; ++i) {
      const int filter = 3 * ((1 << (o + 1)) * (i + 1) + 1);
      const int step = options_.initial_step << o;
      octave_filters[o].push_back(filter);
      if (!layers.count(filter) && filter < std::min(rows_, cols_)) {
        ResponseLayer layer;
        layer.filter = filter;
        layer.step = step;
        layers.emplace(filter, std::move(layer));
      }
    }
  }
  auto t0 = Clock::now();
  std::vector<ResponseLayer*> todo;
  for (auto& kv : layers) todo.push_back(&kv.second);
  if (options_.threads > 1 && todo.size() > 1) {
    // Alternate layers between two threads: cost per layer falls with the step, so interleave.
    std::thread worker([&] { for (size_t k = 1; k < todo.size(); k += 2) compute_layer(I, *todo[k]); });
    for (size_t k = 0; k < todo.size(); k += 2) compute_layer(I, *todo[k]);
    worker.join();
  } else {
    for (auto* layer : todo) compute_layer(I, *layer);
  }
  timings_.responses_ms = ms_since(t0);

  t0 = Clock::now();
  const float threshold = float(options_.hessian_threshold);
  std::vector<cv::KeyPoint> keypoints;
  for (int o = 0; o < O; ++o) {
    for (int i = 1; i + 1 < N; ++i) {
      auto fb = layers.find(octave_filters[o][i - 1]);
      auto fm = layers.find(octave_filters[o][i]);
      auto ft = layers.find(octave_filters[o][i + 1]);
      if (fb == layers.end() || fm == layers.end() || ft == layers.end()) continue;
      const ResponseLayer &b = fb->second, &m = fm->second, &t = ft->second;
      const int st = t.step;
      // Sample (r, c) of the top layer's grid, i.e. image (r * st, c * st), read from each
      // layer by integer index: the finer layers' steps divide st (powers of two of the same
      // initial step), so no per-access division is needed.
      const LayerView B(b, st), Mv(m, st), T(t, st);
      const int border = (t.filter + 1) / (2 * st) + 1;
      for (int r = border; r < t.height - border; ++r) {
        for (int c = border; c < t.width - border; ++c) {
          const float v = Mv.at(r, c);
          if (v < threshold) continue;
          bool is_max = true;
          for (int dr = -1; dr <= 1 && is_max; ++dr)
            for (int dc = -1; dc <= 1; ++dc) {
              if (T.at(r + dr, c + dc) >= v || B.at(r + dr, c + dc) >= v || ((dr || dc) && Mv.at(r + dr, c + dc) >= v)) {
                is_max = false;
                break;
              }
            }
          if (!is_max) continue;
          // Quadratic fit in (x, y, scale) on the top layer's sampling grid.
          auto M = [&](int dr, int dc) { return double(Mv.at(r + dr, c + dc)); };
          auto Tp = [&](int dr, int dc) { return double(T.at(r + dr, c + dc)); };
          auto Bm = [&](int dr, int dc) { return double(B.at(r + dr, c + dc)); };
          const double vv = v;
          const double gx = (M(0, 1) - M(0, -1)) / 2, gy = (M(1, 0) - M(-1, 0)) / 2, gs = (Tp(0, 0) - Bm(0, 0)) / 2;
          const double hxx = M(0, 1) + M(0, -1) - 2 * vv, hyy = M(1, 0) + M(-1, 0) - 2 * vv;
          const double hss = Tp(0, 0) + Bm(0, 0) - 2 * vv;
          const double hxy = (M(1, 1) - M(1, -1) - M(-1, 1) + M(-1, -1)) / 4;
          const double hxs = (Tp(0, 1) - Tp(0, -1) - Bm(0, 1) + Bm(0, -1)) / 4;
          const double hys = (Tp(1, 0) - Tp(-1, 0) - Bm(1, 0) + Bm(-1, 0)) / 4;
          cv::Matx33d H(hxx, hxy, hxs, hxy, hyy, hys, hxs, hys, hss);
          cv::Vec3d g(gx, gy, gs), off;
          if (!cv::solve(H, -g, off, cv::DECOMP_LU)) continue;
          // Accept offsets up to one sample (as OpenCV's SURF): rejecting |offset| >= 0.5 loses
          // ~10% repeatability under scale change for no gain in localisation.
          if (std::fabs(off[0]) > 1.0 || std::fabs(off[1]) > 1.0 || std::fabs(off[2]) > 1.0) continue;
          const float size = float(m.filter + off[2] * (m.filter - b.filter));
          cv::KeyPoint kp(cv::Point2f(float((c + off[0]) * st), float((r + off[1]) * st)), size, 0.f, v, o);
          kp.class_id = Mv.laplacian_at(r, c);
          keypoints.push_back(kp);
        }
      }
    }
  }
  if (options_.max_features > 0 && int(keypoints.size()) > options_.max_features) {
    std::nth_element(keypoints.begin(), keypoints.begin() + options_.max_features, keypoints.end(),
                     [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
    keypoints.resize(options_.max_features);
  }
  timings_.extrema_ms = ms_since(t0);
  return keypoints;
}

void Surf::compute_prepared(std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors) {
  const Integral I{integral_.ptr<int32_t>(), int(integral_.step1()), rows_, cols_};
  auto t0 = Clock::now();
  if (!options_.upright) {
    parallel_range(keypoints.size(), options_.threads, [&](size_t a, size_t b) {
      for (size_t k = a; k < b; ++k) keypoints[k].angle = float(dominant_orientation(I, keypoints[k]) * 180.0 / kPi);
    });
  } else {
    for (auto& kp : keypoints) kp.angle = 0.f;
  }
  timings_.orientation_ms = ms_since(t0);
  t0 = Clock::now();
  descriptors.create(int(keypoints.size()), descriptor_size(), CV_32F);
  parallel_range(keypoints.size(), options_.threads, [&](size_t a, size_t b) {
    for (size_t k = a; k < b; ++k) describe(I, keypoints[k], options_.extended, descriptors.ptr<float>(int(k)));
  });
  timings_.descriptor_ms = ms_since(t0);
}

std::vector<cv::KeyPoint> Surf::detect(const cv::Mat& gray) {
  prepare(gray);
  return detect_prepared();
}

void Surf::compute(const cv::Mat& gray, std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors) {
  prepare(gray);
  for (const auto& kp : keypoints)
    if (!(kp.size > 0) || !std::isfinite(kp.pt.x) || !std::isfinite(kp.pt.y))
      throw InputError("keypoints", "size/pt", "SURF descriptor needs finite positions and size > 0");
  compute_prepared(keypoints, descriptors);
}

void Surf::compute_on_last_image(std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors) {
  if (integral_.empty()) throw std::logic_error("Surf::compute_on_last_image before detect()");
  compute_prepared(keypoints, descriptors);
}

void Surf::detect_and_compute(const cv::Mat& gray, std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors) {
  prepare(gray);
  keypoints = detect_prepared();
  compute_prepared(keypoints, descriptors);
}

std::string surf_simd_path() { return response_kernel().name; }

void set_surf_simd_enabled(bool enabled) {
  if (enabled) {
    response_kernel() = ResponseKernel::best(false);
  } else {
    response_kernel() = ResponseKernel{};
  }
}

}  // namespace kestrel::features
