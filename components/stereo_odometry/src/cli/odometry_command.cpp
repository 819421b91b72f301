// CLI: `kestrel odometry run` (VO over a dataset -> TUM + stats) and `kestrel bench odometry`.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <sstream>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/common/progress.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/features/stereo_sequence.h"
#include "kestrel/features/surf.h"
#include "kestrel/stereo_odometry/stereo_odometry.h"
#include "kestrel/stereo_odometry/trajectory_metrics.h"

namespace kf = kestrel::features;
namespace vo = kestrel::stereo_odometry;

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) * 1e3 + double(t.tv_nsec) * 1e-6;
}

vo::StereoOdometryOptions options_from_args(kestrel::cli::Args& args) {
  vo::StereoOdometryOptions o;
  o.features.method = args.get("features", o.features.method);
  o.features.max_features = int(args.get_int("max-features", o.features.max_features));
  o.min_inliers = int(args.get_int("min-inliers", o.min_inliers));
  o.target_detections = int(args.get_int("target-detections", o.target_detections));
  o.reference_focal_px = args.get_double("reference-focal", o.reference_focal_px);
  o.features.surf.initial_step = int(args.get_int("surf-step", o.features.surf.initial_step));
  o.estimator.inlier_threshold_px = args.get_double("inlier-px", o.estimator.inlier_threshold_px);
  o.search_radius_px = args.get_double("search-radius", o.search_radius_px);
  o.reference_tracking = !args.flag("frame-to-frame");
  o.reference_max_translation_m = args.get_double("reference-translation", o.reference_max_translation_m);
  o.reference_gate_chi2 = args.get_double("reference-chi2", o.reference_gate_chi2);
  try {
    o.validate();
    kf::FeatureExtractor probe(o.features);
  } catch (const std::invalid_argument& e) {
    throw kestrel::cli::UsageError(e.what());
  }
  return o;
}

/// ATE, relative error over `segment_m` and the KITTI-style average of the relative errors
/// over 1, 2, 3, 4 and 5 m segments, as JSON keys of `j`.
void add_errors(const kestrel::Trajectory& est, const kestrel::Trajectory& gt, double segment_m, nlohmann::json* j) {
  const auto ate = vo::absolute_trajectory_error(est, gt);
  (*j)["ate"] = {{"pairs", ate.pairs},
                 {"rmse_m", ate.rmse_m},
                 {"max_m", ate.max_m},
                 {"max_excursion_m", ate.max_excursion_m},
                 {"estimate_travel_m", ate.estimate_travel_m},
                 {"groundtruth_travel_m", ate.groundtruth_travel_m}};
  const auto rte = vo::relative_translation_error(est, gt, segment_m);
  (*j)["relative_error"] = {{"segment_m", segment_m},
                            {"segments", rte.segments},
                            {"translation_mean_percent", rte.mean_percent},
                            {"translation_median_percent", rte.median_percent},
                            {"rotation_deg_per_m", rte.rotation_deg_per_m}};
  double t_sum = 0, r_sum = 0;
  size_t count = 0;
  for (int length = 1; length <= 5; ++length) {
    const auto e = vo::relative_translation_error(est, gt, double(length));
    t_sum += e.mean_percent * double(e.segments);
    r_sum += e.rotation_deg_per_m * double(e.segments);
    count += e.segments;
  }
  (*j)["relative_error_1_to_5m"] = {{"segments", count},
                                    {"translation_mean_percent", count ? t_sum / double(count) : 0.0},
                                    {"rotation_deg_per_m", count ? r_sum / double(count) : 0.0}};
}

int run_odometry(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json", "camera-base", "frame-to-frame"});
  const std::string dataset = args.require("dataset");
  const std::string format = args.get("format", "");
  const std::string out = args.require("out");
  const std::string stats_path = args.get("stats", "");
  const std::string gt_path = args.get("groundtruth", "");
  const double segment_m = args.get_double("segment", 5.0);
  const long frames_wanted = args.get_int("frames", 0);
  const bool json = args.flag("json");
  const bool camera_base = args.flag("camera-base");
  vo::StereoOdometryOptions options = options_from_args(args);
  args.reject_unknown();
  if (format != "" && format != "euroc" && format != "kitti")
    throw kestrel::cli::UsageError("--format must be euroc or kitti");

  const auto seq = kf::StereoSequence::open(dataset, format);
  // EuRoC: report the body (IMU) frame the ground truth uses, unless --camera-base.
  if (seq.format() == "euroc" && !camera_base) options.T_base_camera = seq.T_body_left_camera();
  vo::StereoOdometry odometry(seq.rectified(), options);
  const size_t n = frames_wanted > 0 ? std::min(seq.size(), size_t(frames_wanted)) : seq.size();

  kestrel::Trajectory trajectory;
  std::ofstream stats;
  if (!stats_path.empty()) {
    stats.open(stats_path);
    if (!stats) throw kestrel::InputError(stats_path, "file", "cannot write");
    stats << "t,status,keyframe,features_left,features_right,stereo_matches,temporal_matches,inliers,rms_px,"
             "detect_ms,describe_ms,match_ms,estimate_ms,total_ms,x,y,z,vx,vy,vz,wx,wy,wz,detected_left,"
             "surf_threshold,reference_age,reference_chi2\n";
  }
  int resets = 0, lost = 0, recovered = 0, keyframes = 0, retried = 0, against_reference = 0, max_reference_age = 0;
  std::vector<double> vo_ms;
  kestrel::Progress progress("odometry", n, json);
  const auto wall0 = std::chrono::steady_clock::now();
  for (size_t i = 0; i < n; ++i) {
    const auto f = seq.frame(i);
    const vo::OdometryResult r = odometry.process(f.t, f.left, f.right);
    vo_ms.push_back(r.timings.total_ms);
    resets += r.status == vo::TrackingStatus::kReset;
    recovered += r.recovered;
    lost += r.status == vo::TrackingStatus::kLost;
    retried += r.retried;
    against_reference += r.against_reference;
    max_reference_age = std::max(max_reference_age, r.reference_age);
    keyframes += r.is_keyframe;
    trajectory.push_back({f.t, r.T_odom_base});
    if (stats) {
      const auto p = r.T_odom_base.translation();
      char buf[512];
      std::snprintf(buf, sizeof buf,
                    "%.9f,%s,%d,%d,%d,%d,%d,%d,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.6f,%.6f,%.6f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%d,%.3g,%d,%.3g\n",
                    f.t, vo::to_string(r.status), int(r.is_keyframe), r.features_left, r.features_right,
                    r.stereo_matches, r.temporal_matches, r.inliers, r.rms_px, r.timings.detect_ms,
                    r.timings.describe_ms, r.timings.match_ms, r.timings.estimate_ms, r.timings.total_ms, p.x(), p.y(),
                    p.z(), r.twist[0], r.twist[1], r.twist[2], r.twist[3], r.twist[4], r.twist[5],
                    r.detected_left, r.detector_threshold, r.against_reference ? r.reference_age : 1, r.reference_chi2);
      stats << buf;
    }
    if (!json && r.status != vo::TrackingStatus::kOk)
      std::cerr << "frame " << i << " t=" << f.t << ": " << vo::to_string(r.status) << " - " << r.status_reason << "\n";
    progress.update(i + 1);
  }
  progress.finish();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  kestrel::write_trajectory(out, trajectory, kestrel::TrajectoryFormat::kTum);

  nlohmann::json j{{"dataset", dataset},
                   {"format", seq.format()},
                   {"features", options.features.method},
                   {"frames", n},
                   {"lost", lost},
                   {"resets", resets},
                   {"recovered", recovered},
                   {"retried_from_zero_motion", retried},
                   {"reference_tracking", options.reference_tracking},
                   {"against_reference", against_reference},
                   {"max_reference_age", max_reference_age},
                   {"keyframes", keyframes},
                   {"vo_ms_median", median(vo_ms)},
                   {"wall_s_including_io_and_rectification", wall_s},
                   {"out", out}};
  const auto& last = trajectory.back().T_world_body.translation();
  const auto& first_p = trajectory.front().T_world_body.translation();
  j["end_to_start_m"] = (last - first_p).norm();
  if (!gt_path.empty()) {
    const auto gt = kestrel::read_trajectory(gt_path, kestrel::TrajectoryFormat::kTum);
    add_errors(trajectory, gt, segment_m, &j);
  }
  if (json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "frames " << n << ", lost " << lost << ", resets " << resets << ", recovered " << recovered
              << ", keyframes " << keyframes
              << ", VO median " << median(vo_ms) << " ms/frame, end-to-start " << j["end_to_start_m"].get<double>()
              << " m\n";
    if (j.contains("ate"))
      std::cout << "ATE (SE3-aligned) rmse " << j["ate"]["rmse_m"].get<double>() << " m over "
                << j["ate"]["pairs"].get<size_t>() << " poses; max excursion "
                << j["ate"]["max_excursion_m"].get<double>() << " m; relative translation error over "
                << segment_m << " m segments: mean " << j["relative_error"]["translation_mean_percent"].get<double>()
                << " % (" << j["relative_error"]["segments"].get<size_t>() << " segments)\n";
    std::cout << "wrote " << out << (stats_path.empty() ? "" : " and " + stats_path) << "\n";
  }
  return lost > 0 && size_t(lost) == n - 1 ? kestrel::cli::kFailure : kestrel::cli::kOk;
}

int run_eval(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const std::string est_path = args.require("est"), gt_path = args.require("gt");
  const double segment_m = args.get_double("segment", 5.0);
  const bool json = args.flag("json");
  args.reject_unknown();
  if (!(segment_m > 0)) throw kestrel::cli::UsageError("--segment must be > 0");
  const auto est = kestrel::read_trajectory(est_path, kestrel::TrajectoryFormat::kTum);
  const auto gt = kestrel::read_trajectory(gt_path, kestrel::TrajectoryFormat::kTum);
  nlohmann::json j{{"est", est_path}, {"gt", gt_path}};
  add_errors(est, gt, segment_m, &j);
  if (json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "ATE (SE3-aligned) rmse " << j["ate"]["rmse_m"].get<double>() << " m; relative translation error over "
              << segment_m << " m: mean " << j["relative_error"]["translation_mean_percent"].get<double>()
              << " %, median " << j["relative_error"]["translation_median_percent"].get<double>() << " %, "
              << j["relative_error"]["rotation_deg_per_m"].get<double>() << " deg/m; 1..5 m average "
              << j["relative_error_1_to_5m"]["translation_mean_percent"].get<double>() << " %\n";
  }
  return kestrel::cli::kOk;
}

int run_bench(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const std::string dataset = args.get("dataset", "../shared/data/euroc-V1_01-micro");
  const long frames_wanted = args.get_int("frames", 60);
  const long repeats = args.get_int("repeats", 3);
  const std::string methods = args.get("methods", "usurf,usurf:scalar,surf,orb");
  const bool json = args.flag("json");
  args.reject_unknown();
  if (repeats < 1 || frames_wanted < 3) throw kestrel::cli::UsageError("--repeats >= 1 and --frames >= 3");

  // Rectified real frames, centre-cropped to 640x480 (the principal point moves with the crop).
  const auto seq = kf::StereoSequence::open(dataset, "");
  kestrel::StereoCalibration calib = seq.rectified();
  const int W = 640, H = 480;
  if (calib.width < W || calib.height < H) throw kestrel::InputError(dataset, "size", "frames smaller than 640x480");
  const int x0 = (calib.width - W) / 2, y0 = (calib.height - H) / 2;
  calib.cx -= x0;
  calib.cy -= y0;
  calib.width = W;
  calib.height = H;
  const size_t n = std::min(seq.size(), size_t(frames_wanted));
  std::vector<kf::StereoFrame> frames;
  for (size_t i = 0; i < n; ++i) {
    auto f = seq.frame(i);
    f.left = f.left(cv::Rect(x0, y0, W, H)).clone();
    f.right = f.right(cv::Rect(x0, y0, W, H)).clone();
    frames.push_back(std::move(f));
  }

  const double baseline_fps = 25.0;  // libviso2 (StereoScan, Geiger et al. 2011), VO incl. matching
  nlohmann::json rows = nlohmann::json::array();
  std::ostringstream table;
  table << "VO at 640x480 on " << n << " real rectified EuRoC frames x " << repeats
        << " repeats, one thread, no disparity; medians per frame\n\n"
        << "| features | wall ms/frame | CPU ms/frame | fps (wall) | fps (CPU) | vs libviso2 25 fps (wall) | "
           "detect | describe | match | estimate | inliers |\n"
        << "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  std::stringstream ms(methods);
  std::string method;
  while (std::getline(ms, method, ',')) {
    vo::StereoOdometryOptions o;
    // "<method>:scalar" = the same method with SURF's scalar reference response loop (the
    // same-run baseline of the SIMD kernels; the results are bit-identical).
    const bool scalar = method.size() > 7 && method.compare(method.size() - 7, 7, ":scalar") == 0;
    o.features.method = scalar ? method.substr(0, method.size() - 7) : method;
    kf::set_surf_simd_enabled(!scalar);
    std::vector<double> wall, cpu, det, des, mat, est, inl;
    for (long rep = 0; rep < repeats; ++rep) {
      vo::StereoOdometry odometry(calib, o);
      for (size_t i = 0; i < n; ++i) {
        const double c0 = thread_cpu_ms();
        const auto r = odometry.process(frames[i].t, frames[i].left, frames[i].right);
        const double c = thread_cpu_ms() - c0;
        if (i == 0) continue;  // the first frame has no motion estimation
        wall.push_back(r.timings.total_ms);
        cpu.push_back(c);
        det.push_back(r.timings.detect_ms);
        des.push_back(r.timings.describe_ms);
        mat.push_back(r.timings.match_ms);
        est.push_back(r.timings.estimate_ms);
        inl.push_back(r.inliers);
      }
    }
    const double w = median(wall), c = median(cpu);
    char buf[512];
    std::snprintf(buf, sizeof buf, "| %s | %.2f | %.2f | %.1f | %.1f | %.2fx | %.2f | %.2f | %.2f | %.2f | %.0f |\n",
                  method.c_str(), w, c, 1000 / w, 1000 / c, (1000 / w) / baseline_fps, median(det), median(des),
                  median(mat), median(est), median(inl));
    table << buf;
    rows.push_back({{"features", method}, {"wall_ms", w}, {"cpu_ms", c}, {"fps_wall", 1000 / w},
                    {"fps_cpu", 1000 / c}, {"speedup_vs_libviso2_wall", (1000 / w) / baseline_fps},
                    {"detect_ms", median(det)}, {"describe_ms", median(des)}, {"match_ms", median(mat)},
                    {"estimate_ms", median(est)}, {"inliers", median(inl)}, {"target_60fps_wall", 1000 / w >= 60},
                    {"target_60fps_cpu", 1000 / c >= 60}});
  }
  kf::set_surf_simd_enabled(true);
  table << "\nSURF response kernel: " << kf::surf_simd_path() << "\n";
  if (json) {
    std::cout << nlohmann::json{{"area", "odometry"}, {"surf_kernel", kf::surf_simd_path()}, {"image_size", {W, H}}, {"frames", n}, {"repeats", repeats},
                                {"baseline", "libviso2 25 fps"}, {"results", rows}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << table.str();
  }
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND(
    "odometry run", "Run stereo visual odometry over a dataset (EuRoC/KITTI layout)",
    "kestrel odometry run --dataset DIR [--format euroc|kitti] [--features usurf|surf|orb|...]\n"
    "                     --out est.tum [--stats stats.csv] [--groundtruth gt.tum] [--frames N]\n"
    "                     [--segment 5] [--max-features N] [--min-inliers N] [--camera-base] [--json]\n"
    "                     [--target-detections 800] [--reference-focal 420] [--surf-step 2] [--inlier-px 2] [--search-radius 80]\n"
    "                     [--frame-to-frame] [--reference-translation 0.3] [--reference-chi2 22.5]\n"
    "--frame-to-frame: measure every frame against the previous one instead of the reference frame;\n"
    "--target-detections: adaptive SURF threshold target per image (0 = fixed threshold);\n"
    "--reference-focal: focal length (px) the pixel sizes (windows, inlier threshold) are given for,\n"
    "scaled by fx / reference (0 = as given).\n"
    "Raw EuRoC images are rectified from sensor.yaml. Output poses are T_odom_base in TUM format;\n"
    "for EuRoC base = the EuRoC body (IMU) frame unless --camera-base (default optical->body axes).\n"
    "--groundtruth (TUM) adds ATE (SE(3) Umeyama) and the relative translation error over --segment m\n"
    "of ground-truth path to the summary. Exit 1 when every frame was lost.",
    run_odometry);

KESTREL_REGISTER_COMMAND(
    "odometry eval", "ATE and relative errors of a VO trajectory against ground truth (both TUM)",
    "kestrel odometry eval --est est.tum --gt gt.tum [--segment 5] [--json]\n"
    "ATE RMSE after SE(3) Umeyama alignment; relative translation error (% of path) and rotation\n"
    "error (deg/m) over --segment m of ground-truth path from every start pose (no alignment),\n"
    "and the KITTI-style average over 1, 2, 3, 4 and 5 m segments (the numbers `odometry run\n"
    "--groundtruth` prints), without running VO again.",
    run_eval);
KESTREL_REGISTER_COMMAND(
    "bench odometry", "Benchmark VO frames/s at 640x480 against libviso2's 25 fps",
    "kestrel bench odometry [--dataset DIR] [--frames 60] [--repeats 3] [--methods usurf,usurf:scalar,surf,orb]\n"
    "                       [--json]   (M:scalar = method M with SURF's scalar reference response loop)\n"
    "Runs StereoOdometry on real rectified EuRoC frames cropped to 640x480, one thread, no disparity;\n"
    "prints median wall and thread-CPU ms/frame, fps and the ratio to libviso2's 25 fps.",
    run_bench);
