// The VO's last pose, saved so that a supervised restart of the VO process continues the
// trajectory instead of jumping back to `initial_pose` (issue 11: SIGKILL of any component).
//
// The file names the `kestrel launch` run it belongs to (KESTREL_RUN_ID, set by the supervisor
// and inherited by every restart). A state from another run is never resumed: the next flight
// starts where its launch file says, not where the previous flight ended.
//
// Format (text, one key per line, written atomically: temp file + rename):
//   kestrel_vo_state 1
//   run <id>
//   stamp_ns <int64>              the frame stamp of the pose
//   pose <x y z qx qy qz qw>      T_odom_base: metres, unit quaternion (REP-103, odom frame)
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>

namespace kestrel::stereo_odometry {

struct ResumeState {
  std::string run_id;
  int64_t stamp_ns = 0;
  Eigen::Isometry3d T_odom_base = Eigen::Isometry3d::Identity();
};

/// Writes `state` to `path` atomically. Throws kestrel::InputError naming the path on I/O errors.
void save_resume_state(const std::string& path, const ResumeState& state);

/// std::nullopt when `path` does not exist. A file that exists but is malformed, from an
/// unknown version or with a non-finite pose throws kestrel::InputError naming the file, the
/// line and the key: a damaged state is an error, never silently a pose of zero.
std::optional<ResumeState> load_resume_state(const std::string& path);

}  // namespace kestrel::stereo_odometry
