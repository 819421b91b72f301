// EuRoC / KITTI stereo sequence reader with rectification (see stereo_sequence.h).
#include "kestrel/features/stereo_sequence.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "kestrel/common/error.h"

namespace kestrel::features {
namespace fs = std::filesystem;
namespace {

/// timestamp -> filename rows of an EuRoC data.csv.
std::map<int64_t, std::string> read_euroc_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "file", "cannot open");
  std::map<int64_t, std::string> rows;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const auto comma = line.find(',');
    if (comma == std::string::npos) throw InputError(path, "row", "expected 'timestamp,filename'", n);
    int64_t t = 0;
    try {
      size_t used = 0;
      t = std::stoll(line.substr(0, comma), &used);
      if (used != comma) throw std::invalid_argument("trailing");
    } catch (const std::exception&) {
      throw InputError(path, "timestamp", "not an integer nanosecond stamp", n);
    }
    std::string name = line.substr(comma + 1);
    name.erase(0, name.find_first_not_of(' '));
    rows[t] = name;
  }
  return rows;
}

struct EurocCamera {
  cv::Matx33d K;
  std::vector<double> D;
  cv::Matx44d T_BS;
  cv::Size size;
};

EurocCamera read_euroc_sensor(const std::string& path) {
  EurocCamera cam;
  cv::FileStorage fsr;
  try {
    fsr.open(path, cv::FileStorage::READ);
  } catch (const cv::Exception& e) {
    throw InputError(path, "yaml", std::string("cannot parse: ") + e.what());
  }
  if (!fsr.isOpened()) throw InputError(path, "file", "cannot open");
  auto numbers = [&](const cv::FileNode& node, const std::string& field, size_t count) {
    std::vector<double> v;
    if (node.empty() || !node.isSeq()) throw InputError(path, field, "missing or not a sequence");
    for (const auto& x : node) {
      if (!x.isReal() && !x.isInt()) throw InputError(path, field, "non-numeric entry");
      v.push_back(double(x));
      if (!std::isfinite(v.back())) throw InputError(path, field, "NaN/inf entry");
    }
    if (count && v.size() != count)
      throw InputError(path, field, "expected " + std::to_string(count) + " numbers, got " + std::to_string(v.size()));
    return v;
  };
  const auto intr = numbers(fsr["intrinsics"], "intrinsics", 4);
  if (!(intr[0] > 0 && intr[1] > 0)) throw InputError(path, "intrinsics", "focal lengths must be > 0");
  cam.K = cv::Matx33d(intr[0], 0, intr[2], 0, intr[1], intr[3], 0, 0, 1);
  cam.D = numbers(fsr["distortion_coefficients"], "distortion_coefficients", 0);
  if (cam.D.size() != 4 && cam.D.size() != 5) throw InputError(path, "distortion_coefficients", "expected 4 or 5");
  const auto res = numbers(fsr["resolution"], "resolution", 2);
  cam.size = cv::Size(int(res[0]), int(res[1]));
  if (cam.size.width <= 0 || cam.size.height <= 0) throw InputError(path, "resolution", "must be positive");
  const auto T = numbers(fsr["T_BS"]["data"], "T_BS.data", 16);
  for (int i = 0; i < 16; ++i) cam.T_BS(i / 4, i % 4) = T[i];
  const std::string model = std::string(fsr["distortion_model"]);
  if (!model.empty() && model != "radial-tangential" && model != "radtan")
    throw InputError(path, "distortion_model", "only radial-tangential is supported, got '" + model + "'");
  return cam;
}

std::vector<double> parse_kitti_row(const std::string& path, const std::string& key) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "file", "cannot open");
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.rfind(key + ":", 0) != 0) continue;
    std::istringstream ss(line.substr(key.size() + 1));
    std::vector<double> v;
    double x;
    while (ss >> x) v.push_back(x);
    if (v.size() != 12) throw InputError(path, key, "expected 12 numbers", n);
    for (double y : v)
      if (!std::isfinite(y)) throw InputError(path, key, "NaN/inf entry", n);
    return v;
  }
  throw InputError(path, key, "missing");
}

}  // namespace

StereoSequence StereoSequence::open(const std::string& dir, const std::string& format_in) {
  StereoSequence seq;
  std::string format = format_in;
  if (format.empty()) format = fs::exists(fs::path(dir) / "mav0") ? "euroc" : "kitti";
  seq.format_ = format;
  if (format == "euroc") {
    const fs::path cam0 = fs::path(dir) / "mav0" / "cam0", cam1 = fs::path(dir) / "mav0" / "cam1";
    const auto rows0 = read_euroc_csv((cam0 / "data.csv").string());
    const auto rows1 = read_euroc_csv((cam1 / "data.csv").string());
    for (const auto& [t, name] : rows0) {
      auto it = rows1.find(t);
      if (it == rows1.end()) continue;
      const fs::path l = cam0 / "data" / name, r = cam1 / "data" / it->second;
      if (!fs::exists(l) || !fs::exists(r)) continue;  // listed but not shipped
      seq.left_files_.push_back(l.string());
      seq.right_files_.push_back(r.string());
      seq.stamps_ns_.push_back(t);
    }
    if (seq.left_files_.empty()) throw InputError((cam0 / "data.csv").string(), "rows", "no stereo frame with both images present");
    const fs::path calib_yaml = fs::path(dir) / "calib.yaml";
    if (fs::exists(calib_yaml)) {
      seq.calibration_ = StereoCalibration::load(calib_yaml.string());
      // Simulator sequences also ship sensor.yaml: its T_BS places the (already rectified)
      // left camera in the body frame.
      if (fs::exists(cam0 / "sensor.yaml")) {
        const auto c0 = read_euroc_sensor((cam0 / "sensor.yaml").string());
        Eigen::Matrix4d TB;
        for (int i = 0; i < 4; ++i)
          for (int j = 0; j < 4; ++j) TB(i, j) = c0.T_BS(i, j);
        seq.T_body_left_camera_.matrix() = TB;
      }
      if (!seq.calibration_.rectified) {
        if (!seq.calibration_.has_raw)
          throw InputError(calib_yaml.string(), "rectified", "false but no raw left/right model given");
        const auto& c = seq.calibration_;
        cv::Mat K1(3, 3, CV_64F, const_cast<double*>(c.left.K.data())), K2(3, 3, CV_64F, const_cast<double*>(c.right.K.data()));
        cv::Mat R1(3, 3, CV_64F, const_cast<double*>(c.left.R.data())), R2(3, 3, CV_64F, const_cast<double*>(c.right.R.data()));
        cv::Mat P1(3, 4, CV_64F, const_cast<double*>(c.left.P.data())), P2(3, 4, CV_64F, const_cast<double*>(c.right.P.data()));
        const cv::Size size(c.width, c.height);
        cv::initUndistortRectifyMap(K1, c.left.D, R1, P1, size, CV_16SC2, seq.map_left_x_, seq.map_left_y_);
        cv::initUndistortRectifyMap(K2, c.right.D, R2, P2, size, CV_16SC2, seq.map_right_x_, seq.map_right_y_);
        seq.needs_rectification_ = true;
        seq.calibration_.rectified = true;
      }
    } else {
      const auto c0 = read_euroc_sensor((cam0 / "sensor.yaml").string());
      const auto c1 = read_euroc_sensor((cam1 / "sensor.yaml").string());
      // Left camera -> right camera: T_C1_C0 = inv(T_B_C1) * T_B_C0.
      const cv::Matx44d T10 = c1.T_BS.inv() * c0.T_BS;
      cv::Matx33d R;
      cv::Vec3d T;
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) R(i, j) = T10(i, j);
        T[i] = T10(i, 3);
      }
      cv::Mat R1, R2, P1, P2, Q;
      cv::stereoRectify(c0.K, c0.D, c1.K, c1.D, c0.size, R, T, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, 0,
                        c0.size);
      cv::initUndistortRectifyMap(c0.K, c0.D, R1, P1, c0.size, CV_16SC2, seq.map_left_x_, seq.map_left_y_);
      cv::initUndistortRectifyMap(c1.K, c1.D, R2, P2, c0.size, CV_16SC2, seq.map_right_x_, seq.map_right_y_);
      seq.needs_rectification_ = true;
      auto& cal = seq.calibration_;
      cal.width = c0.size.width;
      cal.height = c0.size.height;
      cal.fx = P1.at<double>(0, 0);
      cal.fy = P1.at<double>(1, 1);
      cal.cx = P1.at<double>(0, 2);
      cal.cy = P1.at<double>(1, 2);
      cal.baseline_m = -P2.at<double>(0, 3) / P2.at<double>(0, 0);
      cal.rectified = true;
      cal.fill_rectified_projections();
      // Body <- rectified left camera = T_B_C0 * R1^T (rectification rotates the camera).
      Eigen::Matrix4d TB;
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) TB(i, j) = c0.T_BS(i, j);
      Eigen::Matrix3d R1e;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) R1e(i, j) = R1.at<double>(i, j);
      seq.T_body_left_camera_.matrix() = TB;
      seq.T_body_left_camera_.linear() = TB.block<3, 3>(0, 0) * R1e.transpose();
    }
  } else if (format == "kitti") {
    const fs::path d(dir);
    const auto P0 = parse_kitti_row((d / "calib.txt").string(), "P0");
    const auto P1 = parse_kitti_row((d / "calib.txt").string(), "P1");
    auto& cal = seq.calibration_;
    cal.fx = P0[0];
    cal.fy = P0[5];
    cal.cx = P0[2];
    cal.cy = P0[6];
    if (!(cal.fx > 0)) throw InputError((d / "calib.txt").string(), "P0", "fx must be > 0");
    cal.baseline_m = -P1[3] / P1[0];
    if (!(cal.baseline_m > 0)) throw InputError((d / "calib.txt").string(), "P1", "baseline must be > 0");
    std::vector<std::string> names;
    if (!fs::is_directory(d / "image_0")) throw InputError((d / "image_0").string(), "directory", "missing");
    for (const auto& e : fs::directory_iterator(d / "image_0"))
      if (e.path().extension() == ".png") names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    std::vector<double> times;
    std::ifstream tin((d / "times.txt").string());
    double tv;
    while (tin >> tv) times.push_back(tv);
    for (size_t i = 0; i < names.size(); ++i) {
      if (!fs::exists(d / "image_1" / names[i])) continue;
      seq.left_files_.push_back((d / "image_0" / names[i]).string());
      seq.right_files_.push_back((d / "image_1" / names[i]).string());
      const double t = i < times.size() ? times[i] : 0.1 * double(i);
      seq.stamps_ns_.push_back(int64_t(std::llround(t * 1e9)));
    }
    if (seq.left_files_.empty()) throw InputError((d / "image_0").string(), "images", "no stereo pair found");
    const cv::Mat first = cv::imread(seq.left_files_[0], cv::IMREAD_GRAYSCALE);
    if (first.empty()) throw InputError(seq.left_files_[0], "image", "cannot decode");
    cal.width = first.cols;
    cal.height = first.rows;
    cal.rectified = true;
    cal.fill_rectified_projections();
  } else {
    throw InputError(dir, "format", "unknown dataset format '" + format + "' (euroc|kitti)");
  }
  return seq;
}

StereoFrame StereoSequence::frame(size_t i) const {
  if (i >= size()) throw std::out_of_range("StereoSequence::frame index");
  StereoFrame f;
  f.t_ns = stamps_ns_[i];
  f.t = double(f.t_ns) * 1e-9;
  cv::Mat l = cv::imread(left_files_[i], cv::IMREAD_GRAYSCALE);
  if (l.empty()) throw InputError(left_files_[i], "image", "missing or cannot be decoded");
  cv::Mat r = cv::imread(right_files_[i], cv::IMREAD_GRAYSCALE);
  if (r.empty()) throw InputError(right_files_[i], "image", "missing or cannot be decoded");
  if (l.size() != r.size()) throw InputError(right_files_[i], "size", "left and right image sizes differ");
  if (l.cols != calibration_.width || l.rows != calibration_.height)
    throw InputError(left_files_[i], "size", "image size differs from the calibration");
  if (needs_rectification_) {
    cv::remap(l, f.left, map_left_x_, map_left_y_, cv::INTER_LINEAR);
    cv::remap(r, f.right, map_right_x_, map_right_y_, cv::INTER_LINEAR);
  } else {
    f.left = l;
    f.right = r;
  }
  return f;
}

}  // namespace kestrel::features
