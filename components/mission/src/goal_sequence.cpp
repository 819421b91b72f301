#include "kestrel/mission/goal_sequence.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace kestrel::mission {

void GoalSequenceOptions::validate() const {
  if (!(tolerance_m > 0)) throw std::invalid_argument("goal tolerance_m must be > 0");
  if (!(no_progress_timeout_s >= 0)) throw std::invalid_argument("no_progress_timeout_s must be >= 0");
  if (!(min_progress_m > 0)) throw std::invalid_argument("min_progress_m must be > 0");
}

const char* to_string(TargetOutcome::State s) {
  switch (s) {
    case TargetOutcome::State::kPending: return "pending";
    case TargetOutcome::State::kReached: return "reached";
    case TargetOutcome::State::kSkipped: return "skipped";
    case TargetOutcome::State::kStalled: return "stalled";
  }
  return "?";
}

GoalSequence::GoalSequence(std::vector<Eigen::Vector3d> targets, GoalSequenceOptions options)
    : options_(options) {
  options_.validate();
  if (targets.empty()) throw std::invalid_argument("a mission needs at least a goal");
  for (const auto& p : targets) {
    if (!p.allFinite()) throw std::invalid_argument("non-finite via point or goal");
    TargetOutcome o;
    o.point = p;
    outcomes_.push_back(o);
  }
}

void GoalSequence::start_leg(double t, const Eigen::Vector3d& estimate) {
  leg_started_ = true;
  best_distance_m_ = (estimate - target()).norm();
  progress_anchor_ = estimate;
  last_progress_t_ = t;
}

GoalSequence::Event GoalSequence::update(double t, const Eigen::Vector3d& estimate) {
  if (!estimate.allFinite() || !std::isfinite(t)) return Event::kNone;  // no information: no decision
  if (stalled() || outcomes_.back().state == TargetOutcome::State::kReached) return Event::kNone;
  if (!leg_started_) start_leg(t, estimate);
  const double distance = (estimate - target()).norm();
  // Progress: closer to the target than ever on this leg, or flown on (a planned detour may
  // lead away from the target for a while). Hovering, whatever its reason, is neither.
  const bool closer = distance <= best_distance_m_ - options_.min_progress_m;
  if (closer || (estimate - progress_anchor_).norm() >= options_.min_progress_m) {
    best_distance_m_ = std::min(best_distance_m_, distance);
    progress_anchor_ = estimate;
    last_progress_t_ = t;
  }
  TargetOutcome& current = outcomes_[index_];
  if (!on_goal_leg() && distance < options_.tolerance_m) {
    current.state = TargetOutcome::State::kReached;
    current.t_s = t;
    current.estimate_distance_m = distance;
    ++index_;
    start_leg(t, estimate);
    return Event::kViaReached;
  }
  if (options_.no_progress_timeout_s > 0 && t - last_progress_t_ > options_.no_progress_timeout_s) {
    current.t_s = t;
    current.estimate_distance_m = distance;
    if (on_goal_leg()) {
      current.state = TargetOutcome::State::kStalled;
      return Event::kGoalStalled;
    }
    current.state = TargetOutcome::State::kSkipped;
    ++index_;
    start_leg(t, estimate);
    return Event::kViaSkipped;
  }
  return Event::kNone;
}

void GoalSequence::goal_reached(double t, const Eigen::Vector3d& estimate) {
  TargetOutcome& goal = outcomes_.back();
  goal.state = TargetOutcome::State::kReached;
  goal.t_s = t;
  goal.estimate_distance_m = estimate.allFinite() ? (estimate - goal.point).norm() : NAN;
}

int GoalSequence::skipped() const {
  int n = 0;
  for (const auto& o : outcomes_) n += o.state == TargetOutcome::State::kSkipped;
  return n;
}

std::string GoalSequence::describe_problem() const {
  std::string out;
  auto add = [&out](const char* text) { out += (out.empty() ? "" : "; ") + std::string(text); };
  char buf[256];
  const TargetOutcome& goal = outcomes_.back();
  if (goal.state == TargetOutcome::State::kStalled) {
    std::snprintf(buf, sizeof buf, "no progress toward the goal (%.2f, %.2f, %.2f) for %.0f s (estimate %.2f m from it)",
                  goal.point.x(), goal.point.y(), goal.point.z(), options_.no_progress_timeout_s,
                  goal.estimate_distance_m);
    add(buf);
  }
  for (size_t i = 0; i + 1 < outcomes_.size(); ++i) {
    const TargetOutcome& o = outcomes_[i];
    if (o.state != TargetOutcome::State::kSkipped) continue;
    std::snprintf(buf, sizeof buf, "via point %zu (%.2f, %.2f, %.2f) skipped at t %.1f s: no progress for %.0f s "
                  "(estimate %.2f m from it)",
                  i + 1, o.point.x(), o.point.y(), o.point.z(), o.t_s, options_.no_progress_timeout_s,
                  o.estimate_distance_m);
    add(buf);
  }
  return out;
}

}  // namespace kestrel::mission
