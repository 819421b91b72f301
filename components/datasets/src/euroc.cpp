#include "kestrel/datasets/euroc.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <set>
#include <sstream>

#include "indexed_stream.h"
#include "kestrel/common/log.h"
#include "kestrel/common/parameters.h"

namespace kestrel::datasets {
namespace {

using detail::FrameEntry;
using detail::file_exists;
using detail::join_path;

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

// One camera's data.csv: rows in file order; malformed rows become problems placed after
// the last good time stamp before them. The time stamp, not the file order, orders the frames: a
// row earlier than one above it is delivered at its time and reported as a note; a repeated
// stamp is a problem (which of the two images is that frame cannot be known; the first is kept).
struct CsvRow {
  int64_t t_ns;
  std::string file;
  int line;
};
struct CameraIndex {
  std::string csv_path;
  std::string data_dir;
  std::vector<CsvRow> rows;  // sorted by time after load
  std::vector<std::pair<int64_t, InputError>> problems;
  std::vector<std::string> notes;
};

CameraIndex load_camera_csv(const std::string& cam_dir) {
  CameraIndex index;
  index.csv_path = join_path(cam_dir, "data.csv");
  index.data_dir = join_path(cam_dir, "data");
  std::ifstream in(index.csv_path);
  if (!in) throw InputError(index.csv_path, "", "cannot open camera index (EuRoC layout needs data.csv)");
  std::string line;
  int lineno = 0;
  int64_t last_good = std::numeric_limits<int64_t>::min();
  std::set<int64_t> seen;
  while (std::getline(in, line)) {
    ++lineno;
    const std::string text = trim(line);
    if (text.empty() || text[0] == '#') continue;
    auto fail = [&](const std::string& field, const std::string& message) {
      index.problems.emplace_back(last_good, InputError(index.csv_path, field, message, lineno));
    };
    const auto comma = text.find(',');
    if (comma == std::string::npos || text.find(',', comma + 1) != std::string::npos) {
      fail("row", "expected 2 columns 'timestamp [ns],filename', got '" + text + "'");
      continue;
    }
    const std::string stamp = trim(text.substr(0, comma));
    const std::string file = trim(text.substr(comma + 1));
    char* end = nullptr;
    errno = 0;
    const long long t = std::strtoll(stamp.c_str(), &end, 10);
    if (stamp.empty() || *end != '\0' || errno == ERANGE || t < 0) {
      fail("timestamp", "'" + stamp + "' is not a non-negative integer time stamp in ns");
      continue;
    }
    if (file.empty()) {
      fail("filename", "empty file name");
      continue;
    }
    if (!seen.insert(t).second) {
      fail("timestamp", "duplicate time stamp " + stamp);
      continue;
    }
    if (t < last_good)
      index.notes.push_back(index.csv_path + ":" + std::to_string(lineno) + ": timestamp " + stamp +
                            " is earlier than a row above it (" + std::to_string(last_good) +
                            "): delivered in time order");
    index.rows.push_back({t, file, lineno});
    last_good = std::max<int64_t>(last_good, t);
  }
  std::sort(index.rows.begin(), index.rows.end(), [](const CsvRow& a, const CsvRow& b) { return a.t_ns < b.t_ns; });
  return index;
}

std::string find_mav0(const std::string& dir) {
  if (detail::dir_exists(join_path(dir, "mav0/cam0"))) return join_path(dir, "mav0");
  if (detail::dir_exists(join_path(dir, "cam0"))) return dir;
  return join_path(dir, "mav0");
}

}  // namespace

bool is_euroc_dir(const std::string& dir) {
  return file_exists(join_path(dir, "mav0/cam0/data.csv")) || file_exists(join_path(dir, "cam0/data.csv"));
}

EurocCamera load_euroc_camera(const std::string& path) {
  std::string text = read_text(path);
  // OpenCV-style "%YAML:1.0" directive is not YAML 1.2; blank it keeping line numbers.
  if (text.rfind("%YAML", 0) == 0) text[0] = '#';
  const Parameters p = Parameters::from_string(text, path);
  // Missing keys are reported here: Parameters::fail() cannot point at a key that is absent.
  for (const char* key : {"T_BS", "resolution", "intrinsics", "distortion_coefficients"})
    if (!p.has(key)) throw InputError(path, key, "missing (required in an EuRoC camera sensor.yaml)");
  EurocCamera cam;

  const Parameters t_bs = p.child("T_BS");
  if (t_bs.get_int("rows", 4) != 4 || t_bs.get_int("cols", 4) != 4) t_bs.fail("rows", "T_BS must be 4x4");
  if (!t_bs.has("data")) throw InputError(path, "T_BS.data", "missing");
  const std::vector<double> m = t_bs.get_doubles("data", {}, 16);
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = m[4 * r + c];
  if ((T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9) t_bs.fail("data", "last row must be 0 0 0 1");
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-3 || R.determinant() < 0)
    t_bs.fail("data", "rotation part is not a rotation matrix");
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  cam.T_body_sensor.linear() = svd.matrixU() * svd.matrixV().transpose();
  cam.T_body_sensor.translation() = T.topRightCorner<3, 1>();

  const auto res = p.get_doubles("resolution", {}, 2);
  for (double v : res)
    if (v < 1 || v > 100000 || v != std::floor(v)) p.fail("resolution", "expected two positive integers [width, height]");
  cam.width = static_cast<int>(res[0]);
  cam.height = static_cast<int>(res[1]);

  const auto k = p.get_doubles("intrinsics", {}, 4);
  if (k[0] <= 0 || k[1] <= 0) p.fail("intrinsics", "focal lengths fu, fv must be positive");
  cam.fu = k[0];
  cam.fv = k[1];
  cam.cu = k[2];
  cam.cv = k[3];

  const std::string camera_model = p.get_string("camera_model", "pinhole");
  if (camera_model != "pinhole") p.fail("camera_model", "'" + camera_model + "' is not supported (pinhole only)");
  const std::string model = p.get_string("distortion_model", "radtan");
  if (model != "radtan" && model != "radial-tangential" && model != "plumb_bob")
    p.fail("distortion_model", "'" + model + "' is not supported (radtan / radial-tangential / plumb_bob)");
  cam.distortion = p.get_doubles("distortion_coefficients", {});
  if (cam.distortion.size() != 4 && cam.distortion.size() != 5)
    p.fail("distortion_coefficients", "expected 4 or 5 radtan coefficients (k1 k2 p1 p2 [k3]), got " +
                                          std::to_string(cam.distortion.size()));
  cam.rate_hz = p.get_double("rate_hz", 0.0, 0.0);
  return cam;
}

StereoCalibration euroc_stereo_calibration(const EurocCamera& left, const EurocCamera& right, double alpha) {
  StereoCalibration calib;
  calib.width = left.width;
  calib.height = left.height;
  calib.rectified = false;
  calib.has_raw = true;
  auto fill = [](const EurocCamera& cam, CameraModel* model) {
    model->K = {cam.fu, 0, cam.cu, 0, cam.fv, cam.cv, 0, 0, 1};
    model->D = cam.distortion;
    model->distortion_model = "plumb_bob";
  };
  fill(left, &calib.left);
  fill(right, &calib.right);
  const Eigen::Isometry3d T_right_left = right.T_body_sensor.inverse() * left.T_body_sensor;
  // cv::stereoRectify asserts (aborts the process) on a zero baseline; report it as bad input.
  const double baseline = T_right_left.translation().norm();
  if (!std::isfinite(baseline) || baseline < 1e-6)
    throw InputError("cam1 sensor.yaml", "T_BS", "cam0 and cam1 extrinsics give a zero stereo baseline");
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) calib.R_left_to_right[3 * r + c] = T_right_left.linear()(r, c);
    calib.T_left_to_right[r] = T_right_left.translation()(r);
  }

  cv::Mat K1(3, 3, CV_64F, calib.left.K.data()), K2(3, 3, CV_64F, calib.right.K.data());
  cv::Mat D1(1, static_cast<int>(calib.left.D.size()), CV_64F, calib.left.D.data());
  cv::Mat D2(1, static_cast<int>(calib.right.D.size()), CV_64F, calib.right.D.data());
  cv::Mat Rlr(3, 3, CV_64F, calib.R_left_to_right.data()), Tlr(3, 1, CV_64F, calib.T_left_to_right.data());
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(K1, D1, K2, D2, cv::Size(calib.width, calib.height), Rlr, Tlr, R1, R2, P1, P2, Q,
                    cv::CALIB_ZERO_DISPARITY, alpha);
  // Row-major copies of the stereoRectify outputs into the ROS CameraInfo-style fields.
  auto copy_row_major = [](const cv::Mat& m, double* out) {
    for (int r = 0; r < m.rows; ++r)
      for (int c = 0; c < m.cols; ++c) *out++ = m.at<double>(r, c);
  };
  copy_row_major(R1, calib.left.R.data());
  copy_row_major(R2, calib.right.R.data());
  copy_row_major(P1, calib.left.P.data());
  copy_row_major(P2, calib.right.P.data());
  const auto& p1 = calib.left.P;
  calib.fx = p1[0];
  calib.fy = p1[5];
  calib.cx = p1[2];
  calib.cy = p1[6];
  calib.baseline_m = -calib.right.P[3] / calib.right.P[0];  // ROS: right Tx = -fx * B
  return calib;
}

struct EurocSource::Impl {
  Impl(ErrorPolicy policy) : stream(policy, "euroc") {}
  detail::IndexedStream stream;
  StereoCalibration calibration;
  Trajectory ground_truth;
  Eigen::Isometry3d T_body_left = Eigen::Isometry3d::Identity();
  bool prerectified = false;
};

EurocSource::EurocSource(const std::string& dir, const EurocOptions& options)
    : impl_(std::make_unique<Impl>(options.on_error)) {
  if (!detail::dir_exists(dir)) throw InputError(dir, "", "dataset folder does not exist");
  const std::string mav0 = find_mav0(dir);
  const std::string cam0_dir = join_path(mav0, "cam0"), cam1_dir = join_path(mav0, "cam1");

  // Calibration: calib.yaml (already rectified) wins; otherwise the raw model.
  const std::string calib_yaml = join_path(dir, "calib.yaml");
  const std::string yaml0 = join_path(cam0_dir, "sensor.yaml"), yaml1 = join_path(cam1_dir, "sensor.yaml");
  if (file_exists(calib_yaml)) {
    impl_->calibration = StereoCalibration::load(calib_yaml);
    impl_->prerectified = impl_->calibration.rectified;
    if (file_exists(yaml0)) impl_->T_body_left = load_euroc_camera(yaml0).T_body_sensor;
  } else {
    const EurocCamera left = load_euroc_camera(yaml0);
    const EurocCamera right = load_euroc_camera(yaml1);
    if (left.width != right.width || left.height != right.height)
      throw InputError(yaml1, "resolution", "differs from cam0 (" + std::to_string(left.width) + "x" +
                                                std::to_string(left.height) + ")");
    try {
      impl_->calibration = euroc_stereo_calibration(left, right, options.rectify_alpha);
    } catch (const InputError&) {  // only the zero-baseline check throws: name the file
      throw InputError(yaml1, "T_BS", "cam0 and cam1 extrinsics give a zero stereo baseline");
    }
    impl_->T_body_left = left.T_body_sensor;
  }
  auto& stream = impl_->stream;
  stream.expected_width = impl_->calibration.width;
  stream.expected_height = impl_->calibration.height;

  // Index and pair the two cameras.
  const CameraIndex cam0 = load_camera_csv(cam0_dir), cam1 = load_camera_csv(cam1_dir);
  SourceStats& st = stream.stats;
  st.left_rows = cam0.rows.size();
  st.right_rows = cam1.rows.size();
  for (const CameraIndex* cam : {&cam0, &cam1}) {
    for (const auto& [t_after, problem] : cam->problems) {
      FrameEntry e;
      e.t_ns = t_after;
      e.problem = problem;
      stream.entries.push_back(std::move(e));
    }
    st.notes.insert(st.notes.end(), cam->notes.begin(), cam->notes.end());
  }
  std::vector<int64_t> t0, t1;
  for (const auto& r : cam0.rows) t0.push_back(r.t_ns);
  for (const auto& r : cam1.rows) t1.push_back(r.t_ns);
  const auto pairs = detail::pair_nearest(t0, t1, options.pair_tolerance_ns);
  st.paired = pairs.size();
  std::vector<bool> used0(t0.size(), false), used1(t1.size(), false);
  for (const auto& [i, j] : pairs) {
    used0[i] = used1[j] = true;
    FrameEntry e;
    e.t_ns = t0[i];
    e.left_path = join_path(cam0.data_dir, cam0.rows[i].file);
    e.right_path = join_path(cam1.data_dir, cam1.rows[j].file);
    for (const auto* side : {&e.left_path, &e.right_path}) {
      if (file_exists(*side)) continue;
      ++st.missing_files;
      const CameraIndex& cam = side == &e.left_path ? cam0 : cam1;
      const CsvRow& row = side == &e.left_path ? cam0.rows[i] : cam1.rows[j];
      e.problem = InputError(*side, "image", "missing (listed in " + cam.csv_path + ":" + std::to_string(row.line) + ")");
      break;
    }
    stream.entries.push_back(std::move(e));
  }
  // Unpaired rows: harmless unless the other camera has the image but lost the row.
  auto unpaired = [&](const CameraIndex& own, const std::vector<bool>& used, const CameraIndex& other,
                      size_t* counter) {
    for (size_t i = 0; i < own.rows.size(); ++i) {
      if (used[i]) continue;
      ++*counter;
      const CsvRow& row = own.rows[i];
      const std::string own_image = join_path(own.data_dir, row.file);
      const std::string other_image = join_path(other.data_dir, row.file);
      if (!file_exists(own_image)) {
        ++st.missing_files;
        ++st.missing_unpaired;
      }
      if (file_exists(other_image)) {
        FrameEntry e;
        e.t_ns = row.t_ns;
        e.problem = InputError(other.csv_path, "row",
                               "no row for time stamp " + std::to_string(row.t_ns) + " although " + other_image +
                                   " exists (" + own.csv_path + ":" + std::to_string(row.line) + " lists it)");
        stream.entries.push_back(std::move(e));
      } else {
        st.notes.push_back(own.csv_path + ":" + std::to_string(row.line) + ": row " + std::to_string(row.t_ns) +
                           " has no partner in the other camera" +
                           (file_exists(own_image) ? "" : " and its image " + own_image + " is missing"));
      }
    }
  };
  unpaired(cam0, used0, cam1, &st.unpaired_left);
  unpaired(cam1, used1, cam0, &st.unpaired_right);
  stream.finalize();

  // Ground truth.
  std::string gt_path = options.ground_truth_path;
  TrajectoryFormat gt_format = TrajectoryFormat::kTum;
  if (gt_path.empty()) {
    const std::string euroc_gt = join_path(mav0, "state_groundtruth_estimate0/data.csv");
    if (file_exists(euroc_gt)) gt_path = euroc_gt;
  }
  if (!gt_path.empty()) {
    if (gt_path.size() >= 4 && gt_path.compare(gt_path.size() - 4, 4, ".csv") == 0) gt_format = TrajectoryFormat::kEuroc;
    impl_->ground_truth = read_trajectory(gt_path, gt_format);
    if (impl_->ground_truth.empty()) throw InputError(gt_path, "", "ground truth holds no poses");
    std::stable_sort(impl_->ground_truth.begin(), impl_->ground_truth.end(),
                     [](const StampedPose& a, const StampedPose& b) { return a.t < b.t; });
  }
  KLOG_DEBUG("euroc", dir << ": " << st.paired << " pairs, " << st.missing_files << " missing images");
}

EurocSource::~EurocSource() = default;
const StereoCalibration& EurocSource::calibration() const { return impl_->calibration; }
std::optional<StereoSample> EurocSource::next() { return impl_->stream.next(); }
size_t EurocSource::size_hint() const { return impl_->stream.readable_frames(); }
const Trajectory& EurocSource::ground_truth() const { return impl_->ground_truth; }
Eigen::Isometry3d EurocSource::T_body_left() const { return impl_->T_body_left; }
const SourceStats& EurocSource::stats() const { return impl_->stream.stats; }
const std::optional<InputError>& EurocSource::error() const { return impl_->stream.error; }
bool EurocSource::prerectified() const { return impl_->prerectified; }

}  // namespace kestrel::datasets
