#include "kestrel/datasets/euroc_writer.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "indexed_stream.h"

namespace kestrel::datasets {
namespace {

void make_dirs(const std::string& path) {
  std::string partial;
  std::istringstream parts(path);
  std::string part;
  if (!path.empty() && path[0] == '/') partial = "/";
  while (std::getline(parts, part, '/')) {
    if (part.empty()) continue;
    partial += part + "/";
    if (::mkdir(partial.c_str(), 0755) != 0 && errno != EEXIST)
      throw InputError(partial, "", std::string("cannot create folder: ") + std::strerror(errno));
  }
}

std::string sensor_yaml(const Eigen::Isometry3d& T_BS, int width, int height, const double* k4,
                        const std::vector<double>& d, double rate_hz, const char* comment) {
  std::ostringstream y;
  y << std::setprecision(15);
  y << "%YAML:1.0\n# Written by Kestrel (EurocWriter).\nsensor_type: camera\ncomment: " << comment << "\n\n";
  y << "# Sensor extrinsics wrt. the body-frame.\nT_BS:\n  cols: 4\n  rows: 4\n  data: [";
  const Eigen::Matrix4d m = T_BS.matrix();
  for (int i = 0; i < 16; ++i) y << m(i / 4, i % 4) << (i < 15 ? (i % 4 == 3 ? ",\n         " : ", ") : "]\n\n");
  if (rate_hz > 0) y << "rate_hz: " << rate_hz << "\n";
  y << "resolution: [" << width << ", " << height << "]\ncamera_model: pinhole\n";
  y << "intrinsics: [" << k4[0] << ", " << k4[1] << ", " << k4[2] << ", " << k4[3] << "] #fu, fv, cu, cv\n";
  y << "distortion_model: radial-tangential\ndistortion_coefficients: [";
  for (size_t i = 0; i < d.size(); ++i) y << d[i] << (i + 1 < d.size() ? ", " : "");
  y << "]\n";
  return y.str();
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw InputError(path, "", "cannot write file");
  out << text;
}

}  // namespace

EurocWriter::EurocWriter(const std::string& dir, const StereoCalibration& c, const Eigen::Isometry3d& T_body_left,
                         double rate_hz)
    : dir_(dir), width_(c.width), height_(c.height) {
  const std::string mav0 = detail::join_path(dir, "mav0");
  if (detail::file_exists(detail::join_path(mav0, "cam0/data.csv")))
    throw InputError(dir, "", "already holds an EuRoC sequence (mav0/cam0/data.csv); refusing to overwrite");
  Eigen::Isometry3d T_left_right = Eigen::Isometry3d::Identity();
  double k_left[4], k_right[4];
  std::vector<double> d_left, d_right;
  if (c.has_raw && !c.rectified) {
    Eigen::Isometry3d T_right_left = Eigen::Isometry3d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) T_right_left.linear()(r, k) = c.R_left_to_right[3 * r + k];
      T_right_left.translation()(r) = c.T_left_to_right[r];
    }
    T_left_right = T_right_left.inverse();
    const double kl[4] = {c.left.K[0], c.left.K[4], c.left.K[2], c.left.K[5]};
    const double kr[4] = {c.right.K[0], c.right.K[4], c.right.K[2], c.right.K[5]};
    std::copy(kl, kl + 4, k_left);
    std::copy(kr, kr + 4, k_right);
    d_left = c.left.D.empty() ? std::vector<double>(4, 0.0) : c.left.D;
    d_right = c.right.D.empty() ? std::vector<double>(4, 0.0) : c.right.D;
  } else {
    T_left_right.translation() = Eigen::Vector3d(c.baseline_m, 0, 0);
    const double k[4] = {c.fx, c.fy, c.cx, c.cy};
    std::copy(k, k + 4, k_left);
    std::copy(k, k + 4, k_right);
    d_left = d_right = std::vector<double>(4, 0.0);
  }
  const Eigen::Isometry3d T_BS[2] = {T_body_left, T_body_left * T_left_right};
  for (int i = 0; i < 2; ++i) {
    cam_dir_[i] = detail::join_path(mav0, i == 0 ? "cam0" : "cam1");
    make_dirs(detail::join_path(cam_dir_[i], "data"));
    write_text(detail::join_path(cam_dir_[i], "sensor.yaml"),
               sensor_yaml(T_BS[i], c.width, c.height, i == 0 ? k_left : k_right, i == 0 ? d_left : d_right, rate_hz,
                           i == 0 ? "left camera" : "right camera"));
    const std::string csv = detail::join_path(cam_dir_[i], "data.csv");
    csv_[i].open(csv, std::ios::trunc);
    if (!csv_[i]) throw InputError(csv, "", "cannot write file");
    csv_[i] << "#timestamp [ns],filename\n";
  }
  if (c.rectified) c.save(detail::join_path(dir, "calib.yaml"));
}

EurocWriter::~EurocWriter() {
  try {
    close();
  } catch (...) {
  }
}

void EurocWriter::write(const StereoSample& s) {
  if (s.t_ns <= last_t_ns_) throw std::invalid_argument("EurocWriter: time stamps must increase");
  const cv::Mat* images[2] = {&s.left, &s.right};
  const std::string name = std::to_string(s.t_ns) + ".png";
  for (int i = 0; i < 2; ++i) {
    if (images[i]->cols != width_ || images[i]->rows != height_ || images[i]->type() != CV_8UC1)
      throw std::invalid_argument("EurocWriter: images must be CV_8UC1 " + std::to_string(width_) + "x" +
                                  std::to_string(height_));
    const std::string path = detail::join_path(cam_dir_[i], "data/" + name);
    if (!cv::imwrite(path, *images[i])) throw InputError(path, "image", "cannot write PNG");
    csv_[i] << s.t_ns << "," << name << "\n";
    if (!csv_[i]) throw InputError(detail::join_path(cam_dir_[i], "data.csv"), "", "write failed");
  }
  last_t_ns_ = s.t_ns;
  ++frames_;
}

void EurocWriter::write_ground_truth(const Trajectory& trajectory) {
  const std::string folder = detail::join_path(dir_, "mav0/state_groundtruth_estimate0");
  make_dirs(folder);
  write_trajectory(detail::join_path(folder, "data.csv"), trajectory, TrajectoryFormat::kEuroc);
}

void EurocWriter::close() {
  for (auto& csv : csv_)
    if (csv.is_open()) csv.close();
}

}  // namespace kestrel::datasets
