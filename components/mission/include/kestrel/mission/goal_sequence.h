// The mission's executive: which target the vehicle flies to — the via points in order, then the
// goal — decided on the vehicle's own ESTIMATED position, as a vehicle without ground truth would.
// Ground truth stays with the scorer: the mission succeeds when the TRUE position reaches the goal
// (components/mission/src/mission.cpp), so a drifted estimate that "arrives" elsewhere fails.
//
// No-progress rule: when for `no_progress_timeout_s` the estimate has neither come `min_progress_m`
// closer to the current target than before nor moved `min_progress_m` (the vehicle hovers: the
// planner found no way there, the goal sits in an obstacle, or the estimate says "here" while the
// vehicle is not), a via point is skipped and the goal is declared stalled. Moving counts, so a
// planned detour away from the target is not mistaken for a stall. Both are reported, so a mission ends with a reason instead of hovering
// until its time budget runs out.
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <string>
#include <vector>

namespace kestrel::mission {

struct GoalSequenceOptions {
  double tolerance_m = 0.7;           ///< a target is reached within this distance (m)
  double no_progress_timeout_s = 30;  ///< seconds without progress before a skip / stall; 0 = never
  double min_progress_m = 0.5;        ///< closer by, or moved by, this much counts as progress (m)
  /// Throws std::invalid_argument naming the first invalid field.
  void validate() const;
};

/// What happened to one target (map frame, m; times in the caller's clock, s).
struct TargetOutcome {
  enum class State { kPending, kReached, kSkipped, kStalled };
  State state = State::kPending;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  double t_s = 0;                 ///< when it was reached / skipped / stalled
  double estimate_distance_m = 0;  ///< estimate -> target at that moment
};
const char* to_string(TargetOutcome::State s);

class GoalSequence {
 public:
  /// `targets`: via points in order, the goal last (at least one point, all finite).
  GoalSequence(std::vector<Eigen::Vector3d> targets, GoalSequenceOptions options);

  enum class Event { kNone, kViaReached, kViaSkipped, kGoalStalled };
  /// Feeds the newest estimated position (map, m) at time t (s, non-decreasing). Advances past a
  /// via point the estimate reached (one per call) or skips one without progress. The goal itself
  /// is never "reached" here (the scorer decides on the true position); it can only stall.
  Event update(double t, const Eigen::Vector3d& estimate);

  size_t index() const { return index_; }
  const Eigen::Vector3d& target() const { return outcomes_[index_].point; }
  bool on_goal_leg() const { return index_ + 1 == outcomes_.size(); }
  bool stalled() const { return outcomes_.back().state == TargetOutcome::State::kStalled; }
  /// Marks the goal reached (by the scorer, on the true position) at time t.
  void goal_reached(double t, const Eigen::Vector3d& estimate);
  /// One per target, via points first, the goal last.
  const std::vector<TargetOutcome>& outcomes() const { return outcomes_; }
  int skipped() const;
  /// The stall and every skipped via point, "; "-separated ("" when neither happened).
  std::string describe_problem() const;

 private:
  void start_leg(double t, const Eigen::Vector3d& estimate);
  GoalSequenceOptions options_;
  std::vector<TargetOutcome> outcomes_;
  size_t index_ = 0;
  bool leg_started_ = false;
  double best_distance_m_ = 0;  // of the current leg
  Eigen::Vector3d progress_anchor_ = Eigen::Vector3d::Zero();  // the estimate at the last progress
  double last_progress_t_ = 0;
};

}  // namespace kestrel::mission
