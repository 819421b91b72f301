#include "kestrel/datasets/kitti.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "indexed_stream.h"
#include "kestrel/common/log.h"

namespace kestrel::datasets {
namespace {

using detail::file_exists;
using detail::join_path;

std::string kitti_image_name(size_t index) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06zu.png", index);
  return name;
}

std::string folder_name(const std::string& dir) {
  std::string d = dir;
  while (d.size() > 1 && d.back() == '/') d.pop_back();
  const auto slash = d.find_last_of('/');
  return slash == std::string::npos ? d : d.substr(slash + 1);
}

}  // namespace

bool is_kitti_dir(const std::string& dir) {
  return detail::dir_exists(join_path(dir, "image_0")) && detail::dir_exists(join_path(dir, "image_1")) &&
         file_exists(join_path(dir, "times.txt"));
}

StereoCalibration parse_kitti_calib(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot open KITTI calibration");
  std::map<std::string, std::vector<double>> rows;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    const auto colon = line.find(':');
    if (colon == std::string::npos) throw InputError(path, "row", "expected 'NAME: values', got '" + line + "'", lineno);
    const std::string key = line.substr(0, colon);
    std::istringstream ss(line.substr(colon + 1));
    std::vector<double> values;
    std::string token;
    while (ss >> token) {
      char* end = nullptr;
      const double v = std::strtod(token.c_str(), &end);
      if (*end != '\0') throw InputError(path, key, "'" + token + "' is not a number", lineno);
      if (!std::isfinite(v)) throw InputError(path, key, "non-finite value", lineno);
      values.push_back(v);
    }
    if (key.size() == 2 && key[0] == 'P' && values.size() != 12)
      throw InputError(path, key, "expected 12 numbers (3x4 projection), got " + std::to_string(values.size()), lineno);
    rows[key] = values;
  }
  for (const char* key : {"P0", "P1"})
    if (!rows.count(key)) throw InputError(path, key, "missing (KITTI calib.txt needs P0 and P1)");
  const auto& p0 = rows["P0"];
  const auto& p1 = rows["P1"];
  if (p0[0] <= 0 || p0[5] <= 0) throw InputError(path, "P0", "focal lengths must be positive");
  if (p1[0] <= 0) throw InputError(path, "P1", "focal length must be positive");
  StereoCalibration calib;
  calib.width = 0;
  calib.height = 0;
  calib.fx = p0[0];
  calib.fy = p0[5];
  calib.cx = p0[2];
  calib.cy = p0[6];
  calib.baseline_m = -(p1[3] - p0[3]) / p1[0];
  if (!(calib.baseline_m > 0)) throw InputError(path, "P1", "baseline -(P1[3]-P0[3])/P1[0] must be positive");
  calib.rectified = true;
  calib.has_raw = false;
  calib.fill_rectified_projections();
  return calib;
}

struct KittiSource::Impl {
  explicit Impl(ErrorPolicy policy) : stream(policy, "kitti") {}
  detail::IndexedStream stream;
  StereoCalibration calibration;
  Trajectory ground_truth;
};

KittiSource::KittiSource(const std::string& dir, const KittiOptions& options)
    : impl_(std::make_unique<Impl>(options.on_error)) {
  if (!detail::dir_exists(dir)) throw InputError(dir, "", "dataset folder does not exist");
  impl_->calibration = parse_kitti_calib(join_path(dir, "calib.txt"));
  auto& stream = impl_->stream;
  SourceStats& st = stream.stats;

  const std::string times_path = join_path(dir, "times.txt");
  std::ifstream in(times_path);
  if (!in) throw InputError(times_path, "", "cannot open (KITTI layout needs times.txt)");
  std::vector<double> times;  // NaN marks a malformed line
  std::string line;
  int lineno = 0;
  int64_t last_good = std::numeric_limits<int64_t>::min();
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    const size_t index = times.size();
    char* end = nullptr;
    const double t = std::strtod(line.c_str(), &end);
    while (end && (*end == ' ' || *end == '\t')) ++end;
    detail::FrameEntry e;
    if (*end != '\0' || !std::isfinite(t) || t < 0) {
      e.t_ns = last_good;
      e.problem = InputError(times_path, "time", "frame " + std::to_string(index) + ": '" + line +
                                                     "' is not a non-negative time in seconds", lineno);
      times.push_back(std::numeric_limits<double>::quiet_NaN());
    } else {
      e.t_ns = static_cast<int64_t>(std::llround(t * 1e9));
      last_good = e.t_ns;
      times.push_back(t);
      e.left_path = join_path(dir, "image_0/" + kitti_image_name(index));
      e.right_path = join_path(dir, "image_1/" + kitti_image_name(index));
      for (const std::string* side : {&e.left_path, &e.right_path}) {
        if (file_exists(*side)) continue;
        ++st.missing_files;
        e.problem = InputError(*side, "image", "missing (frame " + std::to_string(index) + " of " + times_path + ")");
        break;
      }
    }
    stream.entries.push_back(std::move(e));
  }
  if (times.empty()) throw InputError(times_path, "", "no time stamps");
  st.left_rows = st.right_rows = st.paired = times.size();
  // Image size from the first readable left image.
  for (const auto& e : stream.entries) {
    if (e.problem) continue;
    const cv::Mat first = detail::read_mono8(e.left_path, 0, 0);
    impl_->calibration.width = first.cols;
    impl_->calibration.height = first.rows;
    break;
  }
  if (impl_->calibration.width == 0) throw InputError(join_path(dir, "image_0"), "image", "no readable left image");
  stream.expected_width = impl_->calibration.width;
  stream.expected_height = impl_->calibration.height;
  stream.finalize();

  // Ground-truth poses.
  std::string poses = options.poses_path;
  if (poses.empty()) {
    const std::string name = folder_name(dir);
    for (const std::string& candidate : {join_path(dir, "poses.txt"), join_path(dir, "poses/" + name + ".txt"),
                                         join_path(dir, "../../poses/" + name + ".txt")})
      if (file_exists(candidate)) {
        poses = candidate;
        break;
      }
  }
  if (!poses.empty()) {
    Trajectory gt = read_trajectory(poses, TrajectoryFormat::kKitti);
    if (gt.size() != times.size())
      throw InputError(poses, "", "holds " + std::to_string(gt.size()) + " poses but " + times_path + " has " +
                                      std::to_string(times.size()) + " time stamps");
    for (size_t i = 0; i < gt.size(); ++i) {
      if (std::isnan(times[i])) continue;  // malformed time: pose cannot be placed in time
      gt[i].t = times[i];
      impl_->ground_truth.push_back(gt[i]);
    }
  }
}

KittiSource::~KittiSource() = default;
const StereoCalibration& KittiSource::calibration() const { return impl_->calibration; }
std::optional<StereoSample> KittiSource::next() { return impl_->stream.next(); }
size_t KittiSource::size_hint() const { return impl_->stream.readable_frames(); }
const Trajectory& KittiSource::ground_truth() const { return impl_->ground_truth; }
const SourceStats& KittiSource::stats() const { return impl_->stream.stats; }
const std::optional<InputError>& KittiSource::error() const { return impl_->stream.error; }

}  // namespace kestrel::datasets
