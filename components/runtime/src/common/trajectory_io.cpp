#include "kestrel/common/trajectory_io.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "kestrel/common/error.h"

namespace kestrel {
namespace {

std::vector<double> split_numbers(const std::string& line, char sep, const std::string& path, int lineno) {
  std::vector<double> out;
  std::string cleaned = line;
  if (sep != ' ')
    for (char& c : cleaned)
      if (c == sep) c = ' ';
  std::istringstream ss(cleaned);
  std::string tok;
  while (ss >> tok) {
    char* end = nullptr;
    const double v = std::strtod(tok.c_str(), &end);
    if (*end != '\0') throw InputError(path, "row", "'" + tok + "' is not a number", lineno);
    if (!std::isfinite(v)) throw InputError(path, "row", "non-finite value", lineno);
    out.push_back(v);
  }
  return out;
}

Eigen::Quaterniond checked_quaternion(double w, double x, double y, double z, const std::string& path,
                                      int lineno) {
  Eigen::Quaterniond q(w, x, y, z);
  const double n = q.norm();
  if (n < 1e-6) throw InputError(path, "quaternion", "zero-length quaternion", lineno);
  q.coeffs() /= n;
  return q;
}

}  // namespace

TrajectoryFormat parse_trajectory_format(const std::string& name) {
  if (name == "tum") return TrajectoryFormat::kTum;
  if (name == "kitti") return TrajectoryFormat::kKitti;
  if (name == "euroc") return TrajectoryFormat::kEuroc;
  throw std::invalid_argument("unknown trajectory format '" + name + "' (tum|kitti|euroc)");
}

Trajectory read_trajectory(const std::string& path, TrajectoryFormat format) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot open trajectory file");
  Trajectory out;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    StampedPose p;
    if (format == TrajectoryFormat::kTum) {
      const auto v = split_numbers(line, ' ', path, lineno);
      if (v.size() != 8)
        throw InputError(path, "row", "TUM rows need 8 columns (t x y z qx qy qz qw), got " +
                                          std::to_string(v.size()), lineno);
      p.t = v[0];
      p.T_world_body.linear() = checked_quaternion(v[7], v[4], v[5], v[6], path, lineno).toRotationMatrix();
      p.T_world_body.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    } else if (format == TrajectoryFormat::kKitti) {
      const auto v = split_numbers(line, ' ', path, lineno);
      if (v.size() != 12)
        throw InputError(path, "row", "KITTI rows need 12 columns (3x4 row-major), got " +
                                          std::to_string(v.size()), lineno);
      Eigen::Matrix3d R;
      R << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
      // Re-orthonormalise: KITTI files carry ~1e-6 rounding in R.
      Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
      p.T_world_body.linear() = svd.matrixU() * svd.matrixV().transpose();
      p.T_world_body.translation() = Eigen::Vector3d(v[3], v[7], v[11]);
      p.t = static_cast<double>(out.size());
    } else {
      const auto v = split_numbers(line, ',', path, lineno);
      if (v.size() < 8)
        throw InputError(path, "row", "EuRoC ground-truth rows need at least 8 columns, got " +
                                          std::to_string(v.size()), lineno);
      p.t = v[0] * 1e-9;
      p.T_world_body.linear() = checked_quaternion(v[4], v[5], v[6], v[7], path, lineno).toRotationMatrix();
      p.T_world_body.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    }
    out.push_back(p);
  }
  return out;
}

namespace {
void write_pose(std::ostream& out, const StampedPose& p, TrajectoryFormat format) {
  const Eigen::Vector3d t = p.T_world_body.translation();
  const Eigen::Matrix3d R = p.T_world_body.linear();
  if (format == TrajectoryFormat::kTum) {
    const Eigen::Quaterniond q(R);
    out << p.t << ' ' << t.x() << ' ' << t.y() << ' ' << t.z() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z()
        << ' ' << q.w() << '\n';
  } else if (format == TrajectoryFormat::kKitti) {
    out << std::setprecision(9) << std::scientific;
    for (int r = 0; r < 3; ++r)
      out << R(r, 0) << ' ' << R(r, 1) << ' ' << R(r, 2) << ' ' << t(r) << (r < 2 ? ' ' : '\n');
    out << std::fixed;
  } else {
    const Eigen::Quaterniond q(R);
    out << static_cast<long long>(std::llround(p.t * 1e9)) << ',' << t.x() << ',' << t.y() << ',' << t.z() << ','
        << q.w() << ',' << q.x() << ',' << q.y() << ',' << q.z() << '\n';
  }
}
}  // namespace

void write_trajectory(const std::string& path, const Trajectory& trajectory, TrajectoryFormat format) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) throw InputError(path, "", "cannot write trajectory file");
    out << std::setprecision(9) << std::fixed;
    for (const auto& p : trajectory) write_pose(out, p, format);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw InputError(path, "", "cannot rename temp file");
}

TrajectoryWriter::TrajectoryWriter(const std::string& path, TrajectoryFormat format)
    : path_(path), format_(format), out_(path) {
  if (!out_) throw InputError(path, "", "cannot write trajectory file");
  out_ << std::setprecision(9) << std::fixed;
}

void TrajectoryWriter::append(const StampedPose& pose) {
  write_pose(out_, pose, format_);
  out_.flush();
  if (!out_) throw InputError(path_, "", "write failed");
}

}  // namespace kestrel
