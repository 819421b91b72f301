#include "kestrel/stereo_odometry/resume_state.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "kestrel/common/error.h"

namespace kestrel::stereo_odometry {

void save_resume_state(const std::string& path, const ResumeState& state) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) throw InputError(path, "", "cannot write the VO state file");
    const Eigen::Vector3d t = state.T_odom_base.translation();
    const Eigen::Quaterniond q(state.T_odom_base.linear());
    out << "kestrel_vo_state 1\nrun " << state.run_id << "\nstamp_ns " << state.stamp_ns << "\n"
        << std::setprecision(17) << "pose " << t.x() << ' ' << t.y() << ' ' << t.z() << ' ' << q.x() << ' ' << q.y()
        << ' ' << q.z() << ' ' << q.w() << "\n";
    if (!out) throw InputError(path, "", "cannot write the VO state file");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw InputError(path, "", "cannot rename the temp file");
}

std::optional<ResumeState> load_resume_state(const std::string& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  ResumeState s;
  std::string line;
  int number = 0;
  // Each key on its own line, in order; `expect` reads the next line and checks its key.
  auto expect = [&](const std::string& key) {
    ++number;
    if (!std::getline(in, line)) throw InputError(path, key, "missing (truncated file)", number);
    std::istringstream fields(line);
    std::string got;
    fields >> got;
    if (got != key) throw InputError(path, key, "expected '" + key + "', found '" + got + "'", number);
    return fields;
  };
  {
    auto f = expect("kestrel_vo_state");
    int version = 0;
    if (!(f >> version) || version != 1) throw InputError(path, "kestrel_vo_state", "unknown version", number);
  }
  {
    auto f = expect("run");
    if (!(f >> s.run_id)) throw InputError(path, "run", "missing run id", number);
  }
  {
    auto f = expect("stamp_ns");
    if (!(f >> s.stamp_ns)) throw InputError(path, "stamp_ns", "expected an integer", number);
  }
  {
    auto f = expect("pose");
    double v[7];
    for (double& x : v)
      if (!(f >> x)) throw InputError(path, "pose", "expected 7 numbers: x y z qx qy qz qw", number);
    for (double x : v)
      if (!std::isfinite(x)) throw InputError(path, "pose", "contains NaN/inf", number);
    const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
    if (std::abs(q.norm() - 1.0) > 1e-6) throw InputError(path, "pose", "the quaternion is not unit length", number);
    s.T_odom_base = Eigen::Translation3d(v[0], v[1], v[2]) * q;
  }
  return s;
}

}  // namespace kestrel::stereo_odometry
