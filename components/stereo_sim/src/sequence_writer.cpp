#include "kestrel/stereo_sim/sequence_writer.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "kestrel/common/error.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/stereo_sim/image_io.h"

namespace kestrel::sim {

namespace fs = std::filesystem;

namespace {

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  if (!out) throw InputError(path.string(), "", "cannot open for writing");
  out << text;
  if (!out) throw InputError(path.string(), "", "write failed");
}

std::string fmt(double v) {
  std::ostringstream os;
  os << std::setprecision(12) << v;
  std::string s = os.str();
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}

}  // namespace

std::string euroc_camera_yaml(const StereoCalibration& c, const Eigen::Matrix4d& T, double rate_hz,
                              const std::string& comment) {
  std::ostringstream os;
  os << "%YAML:1.0\n"
     << "# General sensor definitions.\n"
     << "sensor_type: camera\n"
     << "comment: " << comment << "\n\n"
     << "# Sensor extrinsics wrt. the body-frame.\n"
     << "T_BS:\n  cols: 4\n  rows: 4\n  data: [";
  for (int r = 0; r < 4; ++r) {
    for (int col = 0; col < 4; ++col) {
      os << fmt(T(r, col));
      if (col < 3) os << ", ";
    }
    if (r < 3) os << ",\n         ";
  }
  os << "]\n\n"
     << "# Camera specific definitions.\n"
     << "rate_hz: " << (rate_hz == std::floor(rate_hz) ? std::to_string(static_cast<long>(rate_hz)) : fmt(rate_hz))
     << "\n"
     << "resolution: [" << c.width << ", " << c.height << "]\n"
     << "camera_model: pinhole\n"
     << "intrinsics: [" << fmt(c.fx) << ", " << fmt(c.fy) << ", " << fmt(c.cx) << ", " << fmt(c.cy)
     << "] #fu, fv, cu, cv\n"
     << "distortion_model: radial-tangential\n"
     << "distortion_coefficients: [0.0, 0.0, 0.0, 0.0]\n";
  return os.str();
}

SequenceSummary write_euroc_sequence(const ScriptedTrajectory& trajectory, StereoRenderer& renderer,
                                     const std::string& out_dir, const SequenceOptions& options,
                                     const std::function<void(size_t, size_t)>& progress) {
  if (!(options.rate_hz > 0.0)) throw InputError(out_dir, "rate", "must be > 0");
  const StereoCalibration& calib = renderer.calibration();
  const fs::path root(out_dir), mav = root / "mav0";
  std::error_code ec;
  for (const char* sub : {"cam0/data", "cam1/data", "state_groundtruth_estimate0"}) {
    fs::create_directories(mav / sub, ec);
    if (ec) throw InputError((mav / sub).string(), "", "cannot create directory: " + ec.message());
  }
  Eigen::Matrix4d T0 = Eigen::Matrix4d::Identity();
  T0.topLeftCorner<3, 3>() = R_body_optical();
  Eigen::Matrix4d T1 = T0;
  T1(1, 3) = -calib.baseline_m;  // right camera: baseline along body -y
  write_text(mav / "cam0/sensor.yaml", euroc_camera_yaml(calib, T0, options.rate_hz, "Kestrel simulator cam0 (left, rectified)"));
  write_text(mav / "cam1/sensor.yaml", euroc_camera_yaml(calib, T1, options.rate_hz, "Kestrel simulator cam1 (right, rectified)"));
  write_text(mav / "body.yaml", "%YAML:1.0\ncomment: Kestrel simulated multirotor (base_link: x forward, y left, z up)\n");
  write_text(mav / "state_groundtruth_estimate0/sensor.yaml",
             "%YAML:1.0\n# General sensor definitions.\nsensor_type: visual-inertial\n"
             "comment: Exact simulator ground truth of the body frame in the map frame.\n\n"
             "# Sensor extrinsics wrt. the body-frame.\nT_BS:\n  cols: 4\n  rows: 4\n"
             "  data: [1.0, 0.0, 0.0, 0.0,\n         0.0, 1.0, 0.0, 0.0,\n         0.0, 0.0, 1.0, 0.0,\n"
             "         0.0, 0.0, 0.0, 1.0]\n");
  calib.save((root / "calib.yaml").string());

  const Trajectory poses = trajectory.sample(options.rate_hz, options.duration_s);
  std::ofstream cam0((mav / "cam0/data.csv").string()), cam1((mav / "cam1/data.csv").string());
  std::ofstream gt((mav / "state_groundtruth_estimate0/data.csv").string());
  if (!cam0 || !cam1 || !gt) throw InputError(mav.string(), "", "cannot write csv files");
  cam0 << "#timestamp [ns],filename\n";
  cam1 << "#timestamp [ns],filename\n";
  gt << "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
        "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], "
        "b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\n";
  gt << std::setprecision(9) << std::fixed;
  Trajectory tum;
  SequenceSummary summary;
  for (size_t k = 0; k < poses.size(); ++k) {
    const StampedPose& sp = poses[k];
    const int64_t t_ns = options.start_ns + static_cast<int64_t>(std::llround(sp.t * 1e9));
    const std::string name = std::to_string(t_ns) + ".png";
    const StereoFrame frame = renderer.render(sp.T_world_body, sp.t);
    write_png((mav / "cam0/data" / name).string(), frame.left, 1);
    write_png((mav / "cam1/data" / name).string(), frame.right, 1);
    cam0 << t_ns << ',' << name << '\n';
    cam1 << t_ns << ',' << name << '\n';
    const Eigen::Vector3d p = sp.T_world_body.translation();
    const Eigen::Quaterniond q(sp.T_world_body.linear());
    const Eigen::Vector3d v = trajectory.velocity(sp.t);
    gt << t_ns << ',' << p.x() << ',' << p.y() << ',' << p.z() << ',' << q.w() << ',' << q.x() << ',' << q.y()
       << ',' << q.z() << ',' << v.x() << ',' << v.y() << ',' << v.z() << ",0,0,0,0,0,0\n";
    tum.push_back({t_ns * 1e-9, sp.T_world_body});
    if (k > 0) summary.path_length_m += (p - poses[k - 1].T_world_body.translation()).norm();
    if (progress) progress(k + 1, poses.size());
  }
  if (!cam0 || !cam1 || !gt) throw InputError(mav.string(), "", "write failed");
  write_trajectory((root / "groundtruth.tum").string(), tum, TrajectoryFormat::kTum);
  summary.frames = poses.size();
  summary.duration_s = poses.empty() ? 0.0 : poses.back().t;
  return summary;
}

}  // namespace kestrel::sim
