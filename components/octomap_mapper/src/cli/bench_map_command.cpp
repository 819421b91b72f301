// kestrel bench map: Kestrel's FastIntegrator vs OctoMap's OcTree::insertPointCloud on the same
// 640x480 stereo-like clouds (synthetic room, moving camera), 0.1 m voxels, 7 m max range.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <iostream>

#include "kestrel/common/cli.h"
#include "kestrel/common/progress.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/octomap_mapper/fast_integrator.h"
#include "kestrel/octomap_mapper/map_io.h"
#include "kestrel/octomap_mapper/synthetic_scene.h"

namespace {

namespace km = kestrel::octomap_mapper;
using Clock = std::chrono::steady_clock;

/// CPU time of the calling thread in ms: on a machine shared with other builds, wall time mostly
/// measures the scheduler, so single-thread comparisons use this.
double thread_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}
double process_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::unique_ptr<octomap::OcTree> tree_for(double res) {
  auto t = std::make_unique<octomap::OcTree>(res);
  t->setProbHit(0.7);
  t->setProbMiss(0.4);
  t->setClampingThresMin(0.1192);
  t->setClampingThresMax(0.971);
  return t;
}

octomap::point3d to_point(const Eigen::Vector3d& p) {
  return octomap::point3d(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
}

int run_bench_map(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const bool json = args.flag("json");
  const int clouds = static_cast<int>(args.get_int("clouds", 6));
  const double res = args.get_double("resolution", 0.1);
  const double max_range = args.get_double("max-range", 7.0);
  const double sigma = args.get_double("disparity-sigma", 0.3);
  const std::string save = args.get("save");
  args.reject_unknown();
  if (clouds < 3) throw kestrel::cli::UsageError("--clouds must be >= 3");
  if (!(res > 0.0)) throw kestrel::cli::UsageError("--resolution must be > 0");
  if (!(max_range > 0.0)) throw kestrel::cli::UsageError("--max-range must be > 0");

  const km::SyntheticScene scene = km::SyntheticScene::room();
  km::PinholeCamera cam;  // 640x480, f = 525 px
  cam.disparity_sigma = sigma;
  struct Frame {
    std::vector<octomap::point3d> points, free_ends;
    octomap::point3d origin;
  };
  std::vector<Frame> frames;
  kestrel::Trajectory camera_path;
  size_t total_rays = 0;
  for (int i = 0; i < clouds; ++i) {
    const double s = double(i) / (clouds - 1);
    const Eigen::Isometry3d T = km::camera_pose_looking(Eigen::Vector3d(-4.0 + 6.0 * s, -1.0 + 1.5 * s, 1.2),
                                                        -0.6 + 1.8 * s, 0.05);
    const km::DepthFrame f = scene.render(cam, T, 1000 + i);
    camera_path.push_back({double(i), T});
    Frame m;
    for (const auto& p : f.points) m.points.push_back(to_point(T * p.cast<double>()));
    for (const auto& d : f.free_rays)
      m.free_ends.push_back(to_point(T * (d.cast<double>() / d.norm() * (2 * max_range + 1))));
    m.origin = to_point(T.translation());
    total_rays += m.points.size() + m.free_ends.size();
    frames.push_back(std::move(m));
  }

  auto reference = tree_for(res);
  auto fast2 = tree_for(res);
  auto fast1 = tree_for(res);
  km::IntegratorOptions o2;
  o2.max_range = max_range;
  o2.threads = 2;
  o2.dynamic_clear_log_odds = 0.0f;  // plain OctoMap semantics: results must be identical
  km::IntegratorOptions o1 = o2;
  o1.threads = 1;
  km::IntegratorOptions os = o1;
  os.force_scalar = true;
  km::FastIntegrator kestrel2(o2), kestrel1(o1), scalar1(os);
  auto fast_scalar = tree_for(res);
  std::vector<double> c_s1;
  std::string kernel = "scalar";
  std::vector<double> t_ref, t_k1, t_k2, c_ref, c_k1, c_k2, p_k2;
  bool identical = true;
  std::string why;
  kestrel::Progress progress("bench map", frames.size(), json);
  for (size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    octomap::Pointcloud cloud;
    cloud.reserve(f.points.size() + f.free_ends.size());
    for (const auto& p : f.points) cloud.push_back(p);
    for (const auto& p : f.free_ends) cloud.push_back(p);
    const double c0 = thread_cpu_ms();
    auto t0 = Clock::now();
    reference->insertPointCloud(cloud, f.origin, max_range, false, false);
    auto t1 = Clock::now();
    const double c1 = thread_cpu_ms();
    kernel = kestrel1.insert(*fast1, f.points, f.origin, f.free_ends).kernel;
    auto t2 = Clock::now();
    const double c2 = thread_cpu_ms();
    const double pc2 = process_cpu_ms();
    kestrel2.insert(*fast2, f.points, f.origin, f.free_ends);
    auto t3 = Clock::now();
    const double pc3 = process_cpu_ms();
    const double cs0 = thread_cpu_ms();
    scalar1.insert(*fast_scalar, f.points, f.origin, f.free_ends);
    c_s1.push_back(thread_cpu_ms() - cs0);
    c_ref.push_back(c1 - c0);
    c_k1.push_back(c2 - c1);
    p_k2.push_back(pc3 - pc2);
    t_ref.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    t_k1.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
    t_k2.push_back(std::chrono::duration<double, std::milli>(t3 - t2).count());
    if (identical && !km::trees_identical(*reference, *fast2, &why)) {
      identical = false;
      why = "cloud " + std::to_string(i) + " (2 threads): " + why;
    }
    if (identical && !km::trees_identical(*reference, *fast_scalar, &why)) {
      identical = false;
      why = "cloud " + std::to_string(i) + " (scalar kernel): " + why;
    }
    if (identical && !km::trees_identical(*reference, *fast1, &why)) {
      identical = false;
      why = "cloud " + std::to_string(i) + " (1 thread): " + why;
    }
    progress.update(i + 1);
  }
  progress.finish();
  if (!save.empty()) {
    km::save_map(*fast2, save + ".ot");
    kestrel::write_trajectory(save + "_trajectory.tum", camera_path, kestrel::TrajectoryFormat::kTum);
  }
  const double rays_per_cloud = double(total_rays) / frames.size();
  const double m_ref = median(t_ref), m_k1 = median(t_k1), m_k2 = median(t_k2);
  const double cm_ref = median(c_ref), cm_k1 = median(c_k1), pm_k2 = median(p_k2), cm_s1 = median(c_s1);
  auto pps = [&](double ms) { return rays_per_cloud / (ms / 1000.0); };
  if (json) {
    nlohmann::json j;
    j["clouds"] = clouds;
    j["resolution_m"] = res;
    j["max_range_m"] = max_range;
    j["rays_per_cloud"] = rays_per_cloud;
    j["leaves"] = reference->getNumLeafNodes();
    j["simd"] = kernel;
    j["kestrel_scalar_1t_cpu_ms_median"] = cm_s1;
    j["ratio_scalar_1t_cpu"] = cm_ref / cm_s1;
    j["baseline"] = "octomap::OcTree::insertPointCloud(lazy_eval=false, discretize=false), liboctomap 1.9.7 (no OpenMP)";
    j["octomap_ms_median"] = m_ref;
    j["kestrel_1t_ms_median"] = m_k1;
    j["kestrel_2t_ms_median"] = m_k2;
    j["octomap_points_per_s"] = pps(m_ref);
    j["kestrel_1t_points_per_s"] = pps(m_k1);
    j["kestrel_2t_points_per_s"] = pps(m_k2);
    j["ratio_1t_wall"] = m_ref / m_k1;
    j["ratio_2t_wall"] = m_ref / m_k2;
    j["octomap_cpu_ms_median"] = cm_ref;
    j["kestrel_1t_cpu_ms_median"] = cm_k1;
    j["kestrel_2t_process_cpu_ms_median"] = pm_k2;
    j["octomap_points_per_cpu_s"] = pps(cm_ref);
    j["kestrel_1t_points_per_cpu_s"] = pps(cm_k1);
    j["ratio_1t_cpu"] = cm_ref / cm_k1;
    j["identical"] = identical;
    if (!identical) j["difference"] = why;
    std::cout << j.dump() << "\n";
  } else {
    std::printf("kestrel bench map: %d clouds of 640x480 rays (%.0f rays/cloud incl. free rays), %.2f m voxels, "
                "%.1f m max range, median per cloud\n",
                clouds, rays_per_cloud, res, max_range);
    std::printf("%-46s %9s %9s %14s %14s %7s %7s\n", "method", "wall ms", "cpu ms", "points/s wall", "points/cpu-s",
                "x wall", "x cpu");
    std::printf("%-46s %9.1f %9.1f %14.0f %14.0f %7.2f %7.2f\n", "OctoMap insertPointCloud (baseline, 1 thread)", m_ref,
                cm_ref, pps(m_ref), pps(cm_ref), 1.0, 1.0);
    std::printf("%-46s %9.1f %9.1f %14.0f %14.0f %7.2f %7.2f\n", std::string("Kestrel FastIntegrator, " + kernel + ", 1 thread").c_str(), m_k1, cm_k1,
                pps(m_k1), pps(cm_k1), m_ref / m_k1, cm_ref / cm_k1);
    std::printf("%-46s %9s %9.1f %14s %14.0f %7s %7.2f\n", "Kestrel FastIntegrator, scalar kernel, 1 thread", "-",
                cm_s1, "-", pps(cm_s1), "-", cm_ref / cm_s1);
    std::printf("%-46s %9.1f %9.1f %14.0f %14s %7.2f %7s\n", std::string("Kestrel FastIntegrator, " + kernel + ", 2 threads").c_str(), m_k2, pm_k2,
                pps(m_k2), "-", m_ref / m_k2, "-");
    std::printf("cpu ms: thread CPU time (1 thread) / process CPU time summed over both threads (2 threads).\n"
                "x = baseline / Kestrel (> 1: Kestrel faster). Wall times are only meaningful on an idle machine.\n");
    std::printf("trees identical leaf by leaf (and serialised): %s%s%s\n", identical ? "yes" : "NO",
                identical ? "" : " - ", identical ? "" : why.c_str());
    std::printf("ray kernel that ran: %s (runtime-dispatched; scalar row = portable fallback)\n", kernel.c_str());
  }
  return identical ? kestrel::cli::kOk : kestrel::cli::kFailure;
}

}  // namespace

KESTREL_REGISTER_COMMAND("bench map", "OctoMap insertion speed: Kestrel FastIntegrator vs OcTree::insertPointCloud",
                         "kestrel bench map [--clouds N>=3] [--resolution 0.1] [--max-range 7] [--disparity-sigma 0.3] "
                         "[--save PREFIX] [--json]\n"
                         "  --save writes the resulting map PREFIX.ot and the camera poses PREFIX_trajectory.tum.\n"
                         "  Same 640x480 stereo-like clouds (synthetic room, moving camera) into both; reports median\n"
                         "  ms per cloud, points/s, ratio, and whether the trees are identical leaf by leaf.\n"
                         "  Exit 1 if the trees differ.\n",
                         run_bench_map);
