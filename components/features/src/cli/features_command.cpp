// CLI: `kestrel features compare` (thesis Table 2.2 / Fig. 2.6 on a stereo sequence) and
// `kestrel bench features` (SURF detect+describe vs OpenCV SIFT/ORB, matching kernels).
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <functional>
#include <memory>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/common/progress.h"
#include "kestrel/features/features.h"
#include "kestrel/features/matching.h"
#include "kestrel/features/stereo_sequence.h"

namespace kf = kestrel::features;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
/// CPU time of the calling thread (ms): on a shared, loaded machine this is the cost of the
/// work itself, while wall time also counts time spent waiting for a core.
double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) * 1e3 + double(t.tv_nsec) * 1e-6;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

struct MethodStats {
  std::string method;
  std::vector<int> features;          // left image, per frame
  std::vector<int> stereo_matches;    // per frame
  std::vector<int> temporal_matches;  // left t-1 -> left t, per frame (first frame: 0)
  std::vector<double> extract_ms;     // detect + describe, both images
  std::vector<double> match_ms;       // stereo + temporal matching
  long total() const {
    long s = 0;
    for (int f : features) s += f;
    return s;
  }
};

double mean_of(const std::vector<int>& v, size_t from = 0) {
  if (v.size() <= from) return 0;
  double s = 0;
  for (size_t i = from; i < v.size(); ++i) s += v[i];
  return s / double(v.size() - from);
}
double mean_of(const std::vector<double>& v) {
  if (v.empty()) return 0;
  double s = 0;
  for (double x : v) s += x;
  return s / double(v.size());
}

/// Features vs frame (thesis Fig. 2.6), drawn with OpenCV.
void draw_plot(const std::vector<MethodStats>& stats, const std::string& path) {
  const int W = 1000, H = 560, left = 70, right = 190, top = 40, bottom = 60;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  int max_y = 1;
  size_t max_x = 1;
  for (const auto& s : stats) {
    for (int f : s.features) max_y = std::max(max_y, f);
    max_x = std::max(max_x, s.features.size());
  }
  max_y = int(std::ceil(max_y * 1.1 / 100.0) * 100);
  const int pw = W - left - right, ph = H - top - bottom;
  auto px = [&](double x) { return left + int(x / std::max<double>(1, double(max_x - 1)) * pw); };
  auto py = [&](double y) { return top + ph - int(y / max_y * ph); };
  cv::rectangle(img, cv::Point(left, top), cv::Point(left + pw, top + ph), cv::Scalar(0, 0, 0), 1);
  for (int k = 0; k <= 5; ++k) {
    const double yv = max_y * k / 5.0;
    cv::line(img, cv::Point(left - 5, py(yv)), cv::Point(left + pw, py(yv)), cv::Scalar(220, 220, 220), 1);
    cv::putText(img, std::to_string(int(yv)), cv::Point(5, py(yv) + 5), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    const double xv = (max_x - 1) * k / 5.0;
    cv::putText(img, std::to_string(int(xv)), cv::Point(px(xv) - 10, top + ph + 20), cv::FONT_HERSHEY_SIMPLEX,
                0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  cv::putText(img, "frame", cv::Point(left + pw / 2 - 20, H - 15), cv::FONT_HERSHEY_SIMPLEX, 0.55,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(img, "features per frame (left image)", cv::Point(left, 25), cv::FONT_HERSHEY_SIMPLEX, 0.6,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  const cv::Scalar colours[] = {{0, 0, 220},   {0, 160, 0},   {220, 0, 0},   {0, 160, 220}, {200, 0, 200},
                                {120, 120, 0}, {0, 100, 255}, {100, 50, 0},  {80, 80, 80},  {255, 120, 120},
                                {0, 200, 120}, {150, 0, 80}};
  for (size_t m = 0; m < stats.size(); ++m) {
    const cv::Scalar c = colours[m % 12];
    const auto& f = stats[m].features;
    for (size_t i = 1; i < f.size(); ++i)
      cv::line(img, cv::Point(px(double(i - 1)), py(f[i - 1])), cv::Point(px(double(i)), py(f[i])), c, 2, cv::LINE_AA);
    const int ly = top + 15 + int(m) * 22;
    cv::line(img, cv::Point(left + pw + 15, ly), cv::Point(left + pw + 45, ly), c, 3);
    cv::putText(img, stats[m].method, cv::Point(left + pw + 52, ly + 5), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  if (!cv::imwrite(path, img)) throw std::runtime_error("cannot write " + path);
}

int run_compare(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const std::string dataset = args.require("dataset");
  const long frames_wanted = args.get_int("frames", 0);
  const std::string out_dir = args.get("out", "features_compare");
  const std::string format = args.get("format", "");
  const long max_features = args.get_int("max-features", 2000);
  const std::string methods_arg =
      args.get("methods", "surf,sift,orb,akaze,kaze,brisk,fast-orb,fast-brisk,gftt-orb,gftt-brisk");
  const bool json = args.flag("json");
  args.reject_unknown();
  if (frames_wanted < 0) throw kestrel::cli::UsageError("--frames must be >= 0");
  if (max_features < 0) throw kestrel::cli::UsageError("--max-features must be >= 0");

  const auto seq = kf::StereoSequence::open(dataset, format);
  const size_t n = frames_wanted > 0 ? std::min(seq.size(), size_t(frames_wanted)) : seq.size();
  const double max_disp = std::max(64.0, seq.rectified().width / 4.0);

  std::vector<kf::FeatureExtractor> extractors;
  std::vector<MethodStats> stats;
  for (const auto& m : split_list(methods_arg)) {
    kf::FeatureOptions o;
    o.method = m;
    o.max_features = int(max_features);
    try {
      extractors.emplace_back(o);
    } catch (const std::invalid_argument& e) {
      throw kestrel::cli::UsageError(std::string("--methods: ") + e.what());
    }
    stats.push_back({m, {}, {}, {}, {}, {}});
  }
  std::vector<kf::FeatureSet> previous(extractors.size());
  kestrel::Progress progress("features compare", n, json);
  for (size_t i = 0; i < n; ++i) {
    const auto frame = seq.frame(i);
    for (size_t m = 0; m < extractors.size(); ++m) {
      auto t0 = Clock::now();
      kf::FeatureSet l = extractors[m].process(frame.left);
      kf::FeatureSet r = extractors[m].process(frame.right);
      stats[m].extract_ms.push_back(ms_since(t0));
      t0 = Clock::now();
      kf::StereoMatchOptions so;
      so.max_disparity = max_disp;
      const auto sm = kf::match_stereo(l, r, so);
      const auto tm = i > 0 ? kf::match_brute_force(previous[m], l) : std::vector<kf::Match>{};
      stats[m].match_ms.push_back(ms_since(t0));
      stats[m].features.push_back(int(l.size()));
      stats[m].stereo_matches.push_back(int(sm.size()));
      stats[m].temporal_matches.push_back(int(tm.size()));
      previous[m] = std::move(l);
    }
    progress.update(i + 1);
  }
  progress.finish();

  fs::create_directories(out_dir);
  std::ostringstream md;
  md << "Features on `" << dataset << "` (" << n << " rectified stereo frames, "
     << seq.rectified().width << "x" << seq.rectified().height << ", max " << max_features
     << " features per image, ratio 0.6 + mutual check, stereo |dy| <= 1.5 px)\n\n"
     << "| method | features (total, left) | features / frame | stereo matches / frame | "
        "matches to previous frame / frame | extract ms / frame (L+R) | match ms / frame |\n"
     << "|---|---:|---:|---:|---:|---:|---:|\n";
  nlohmann::json jm = nlohmann::json::array();
  char buf[512];
  for (const auto& s : stats) {
    std::snprintf(buf, sizeof buf, "| %s | %ld | %.1f | %.1f | %.1f | %.2f | %.2f |\n", s.method.c_str(), s.total(),
                  mean_of(s.features), mean_of(s.stereo_matches), mean_of(s.temporal_matches, 1),
                  mean_of(s.extract_ms), mean_of(s.match_ms));
    md << buf;
    jm.push_back({{"method", s.method},
                  {"features_total", s.total()},
                  {"features_per_frame", mean_of(s.features)},
                  {"stereo_matches_per_frame", mean_of(s.stereo_matches)},
                  {"temporal_matches_per_frame", mean_of(s.temporal_matches, 1)},
                  {"extract_ms_per_frame", mean_of(s.extract_ms)},
                  {"extract_ms_median", median(s.extract_ms)},
                  {"match_ms_per_frame", mean_of(s.match_ms)}});
  }
  const std::string md_path = (fs::path(out_dir) / "features_compare.md").string();
  const std::string png_path = (fs::path(out_dir) / "features_vs_frame.png").string();
  const std::string csv_path = (fs::path(out_dir) / "features_per_frame.csv").string();
  std::ofstream(md_path) << md.str();
  {
    std::ofstream csv(csv_path);
    csv << "method,frame,features,stereo_matches,temporal_matches,extract_ms,match_ms\n";
    for (const auto& s : stats)
      for (size_t i = 0; i < s.features.size(); ++i)
        csv << s.method << ',' << i << ',' << s.features[i] << ',' << s.stereo_matches[i] << ','
            << s.temporal_matches[i] << ',' << s.extract_ms[i] << ',' << s.match_ms[i] << '\n';
  }
  draw_plot(stats, png_path);
  if (json) {
    std::cout << nlohmann::json{{"dataset", dataset}, {"frames", n}, {"methods", jm}, {"table", md_path},
                                {"plot", png_path}, {"csv", csv_path}, {"simd", kf::simd_path()}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << md.str() << "\nwrote " << md_path << ", " << png_path << ", " << csv_path << "\n";
  }
  return kestrel::cli::kOk;
}

/// A real 640x480 frame: the centre crop of the first rectified EuRoC left image, or --image.
cv::Mat bench_image(const std::string& image_path, const std::string& dataset) {
  cv::Mat img;
  if (!image_path.empty()) {
    img = cv::imread(image_path, cv::IMREAD_GRAYSCALE);
    if (img.empty()) throw kestrel::InputError(image_path, "image", "missing or cannot be decoded");
  } else {
    img = kf::StereoSequence::open(dataset, "").frame(0).left;
  }
  if (img.cols < 640 || img.rows < 480) cv::resize(img, img, cv::Size(640, 480), 0, 0, cv::INTER_LINEAR);
  return img(cv::Rect((img.cols - 640) / 2, (img.rows - 480) / 2, 640, 480)).clone();
}

int run_bench(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const std::string image_path = args.get("image", "");
  const std::string dataset = args.get("dataset", "../shared/data/euroc-V1_01-micro");
  const long repeats = args.get_int("repeats", 30);
  const long target = args.get_int("features", 1000);
  const bool json = args.flag("json");
  args.reject_unknown();
  if (repeats < 3) throw kestrel::cli::UsageError("--repeats must be >= 3");
  const cv::Mat img = bench_image(image_path, dataset);

  struct Row {
    std::string name;
    double median_ms;  // wall clock
    double cpu_ms;     // thread CPU time (meaningful for single-thread rows)
    int features;
  };
  std::vector<Row> rows;
  auto time_it = [&](const std::string& name, const std::function<int()>& fn) {
    fn();  // warm-up
    std::vector<double> t, c;
    int n = 0;
    for (long r = 0; r < repeats; ++r) {
      const double c0 = thread_cpu_ms();
      const auto t0 = Clock::now();
      n = fn();
      t.push_back(ms_since(t0));
      c.push_back(thread_cpu_ms() - c0);
    }
    rows.push_back({name, median(t), median(c), n});
  };
  auto surf_run = [&](kf::SurfOptions o) {
    o.hessian_threshold = 0.00005;  // low threshold, then keep the strongest `target`
    o.max_features = int(target);
    auto surf = std::make_shared<kf::Surf>(o);
    return [surf, &img]() {
      std::vector<cv::KeyPoint> k;
      cv::Mat d;
      surf->detect_and_compute(img, k, d);
      return int(k.size());
    };
  };
  time_it("kestrel SURF-64 (1 thread)", surf_run({}));
  {
    kf::SurfOptions o;
    o.threads = 2;
    time_it("kestrel SURF-64 (2 threads)", surf_run(o));
    o.threads = 1;
    o.upright = true;
    time_it("kestrel U-SURF-64 (1 thread)", surf_run(o));
    // Same-run baseline of the SIMD response kernel: the scalar reference loop (bit-identical).
    kf::set_surf_simd_enabled(false);
    o.upright = false;
    time_it("kestrel SURF-64 (1 thread, scalar responses)", surf_run(o));
    o.upright = true;
    time_it("kestrel U-SURF-64 (1 thread, scalar responses)", surf_run(o));
    kf::set_surf_simd_enabled(true);
    o.upright = false;
    o.extended = true;
    time_it("kestrel SURF-128 (1 thread)", surf_run(o));
  }
  auto sift = cv::SIFT::create(int(target));
  time_it("OpenCV SIFT (baseline)", [&] {
    std::vector<cv::KeyPoint> k;
    cv::Mat d;
    sift->detectAndCompute(img, cv::noArray(), k, d);
    return int(k.size());
  });
  auto orb = cv::ORB::create(int(target));
  time_it("OpenCV ORB (baseline)", [&] {
    std::vector<cv::KeyPoint> k;
    cv::Mat d;
    orb->detectAndCompute(img, cv::noArray(), k, d);
    return int(k.size());
  });
  // Matching kernels: brute force 1000 x 1000 SURF descriptors, SIMD vs scalar.
  kf::FeatureOptions fo;
  fo.max_features = int(target);
  fo.surf.hessian_threshold = 0.00005;
  const auto a = kf::FeatureExtractor(fo).process(img);
  cv::Mat shifted;
  cv::warpAffine(img, shifted, cv::getRotationMatrix2D(cv::Point2f(320, 240), 3.0, 1.0), img.size());
  const auto b = kf::FeatureExtractor(fo).process(shifted);
  const std::string simd = kf::simd_path();
  time_it("brute-force L2 match 1000x1000 (" + simd + ")", [&] { return int(kf::match_brute_force(a, b).size()); });
  kf::set_simd_enabled(false);
  time_it("brute-force L2 match 1000x1000 (scalar)", [&] { return int(kf::match_brute_force(a, b).size()); });
  kf::set_simd_enabled(true);

  const double sift_ms = rows[6].median_ms, orb_ms = rows[7].median_ms;
  nlohmann::json jr = nlohmann::json::array();
  std::ostringstream table;
  table << "640x480 real frame, " << repeats << " repeats, medians; SIMD matching path: " << simd
        << "; SURF response kernel: " << kf::surf_simd_path() << "\n\n"
        << "| method | median wall ms | median thread-CPU ms | features | vs SIFT (wall) | vs ORB (wall) |\n"
        << "|---|---:|---:|---:|---:|---:|\n";
  char buf[256];
  for (const auto& r : rows) {
    std::snprintf(buf, sizeof buf, "| %s | %.2f | %.2f | %d | %.2fx | %.2fx |\n", r.name.c_str(), r.median_ms,
                  r.cpu_ms, r.features, sift_ms / r.median_ms, orb_ms / r.median_ms);
    table << buf;
    jr.push_back({{"name", r.name}, {"median_ms", r.median_ms}, {"median_cpu_ms", r.cpu_ms}, {"features", r.features},
                  {"speedup_vs_sift", sift_ms / r.median_ms}, {"speedup_vs_orb", orb_ms / r.median_ms}});
  }
  const double surf_ms = rows[0].median_ms, surf_cpu_ms = rows[0].cpu_ms;
  const double scalar_ratio = rows[9].median_ms / rows[8].median_ms;
  table << "\nSURF-64 detect+describe, 1 thread: " << surf_ms << " ms wall, " << surf_cpu_ms << " ms CPU for "
        << rows[0].features << " features (target <= 15 ms: wall " << (surf_ms <= 15 ? "met" : "NOT met")
        << ", CPU " << (surf_cpu_ms <= 15 ? "met" : "NOT met") << "); SIMD matching " << scalar_ratio
        << "x faster than scalar\n";
  if (json) {
    std::cout << nlohmann::json{{"area", "features"}, {"image_size", {640, 480}}, {"repeats", repeats},
                                {"simd", simd}, {"surf_kernel", kf::surf_simd_path()}, {"results", jr}, {"surf_ms", surf_ms}, {"surf_cpu_ms", surf_cpu_ms},
                                {"surf_target_ms", 15.0}, {"surf_target_met", surf_ms <= 15}, {"surf_target_met_cpu", surf_cpu_ms <= 15},
                                {"simd_speedup_vs_scalar", scalar_ratio}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << table.str();
  }
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND(
    "features compare", "Compare feature detectors on a stereo sequence (thesis Table 2.2, Fig. 2.6)",
    "kestrel features compare --dataset DIR [--format euroc|kitti] [--frames N] [--out DIR]\n"
    "                         [--methods surf,sift,orb,...] [--max-features N] [--json]\n"
    "Per method: features found (total and per frame, left image), rectified stereo matches,\n"
    "matches to the previous frame, extraction and matching time. Writes features_compare.md,\n"
    "features_vs_frame.png and features_per_frame.csv to --out (default ./features_compare).",
    run_compare);

KESTREL_REGISTER_COMMAND(
    "bench features", "Benchmark Kestrel SURF against OpenCV SIFT/ORB on a 640x480 frame",
    "kestrel bench features [--image PATH | --dataset DIR] [--features 1000] [--repeats 30] [--json]\n"
    "Median detect+describe time of Kestrel SURF (64/128, upright, 1/2 threads) vs OpenCV SIFT and\n"
    "ORB (baselines) for ~N features, plus brute-force matching with SIMD vs scalar kernels.",
    run_bench);
