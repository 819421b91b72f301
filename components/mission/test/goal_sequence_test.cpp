// GoalSequence: via points advance on the estimate, the no-progress rule skips a via point and
// stalls the goal, bad input is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "kestrel/mission/goal_sequence.h"

namespace km = kestrel::mission;
using Event = km::GoalSequence::Event;
using State = km::TargetOutcome::State;

namespace {
km::GoalSequenceOptions options(double timeout_s = 10) {
  km::GoalSequenceOptions o;
  o.tolerance_m = 1.0;
  o.no_progress_timeout_s = timeout_s;
  o.min_progress_m = 0.5;
  return o;
}
}  // namespace

TEST(GoalSequence, ViaPointsAdvanceOnTheEstimateAndTheGoalIsLeftToTheScorer) {
  km::GoalSequence s({{10, 0, 2}, {10, 10, 2}, {0, 10, 2}}, options());
  EXPECT_EQ(s.index(), 0u);
  EXPECT_EQ(s.update(0.0, {0, 0, 2}), Event::kNone);
  EXPECT_EQ(s.update(5.0, {9.5, 0, 2}), Event::kViaReached);
  EXPECT_EQ(s.index(), 1u);
  EXPECT_EQ(s.outcomes()[0].state, State::kReached);
  EXPECT_DOUBLE_EQ(s.outcomes()[0].t_s, 5.0);
  EXPECT_FALSE(s.on_goal_leg());
  EXPECT_EQ(s.update(10.0, {10, 9.2, 2}), Event::kViaReached);
  EXPECT_TRUE(s.on_goal_leg());
  // On the goal leg the estimate alone never finishes the mission.
  EXPECT_EQ(s.update(15.0, {0, 10, 2}), Event::kNone);
  EXPECT_EQ(s.outcomes().back().state, State::kPending);
  s.goal_reached(15.0, {0, 10, 2});
  EXPECT_EQ(s.outcomes().back().state, State::kReached);
  EXPECT_EQ(s.skipped(), 0);
  EXPECT_EQ(s.describe_problem(), "");
  EXPECT_EQ(s.update(100.0, {0, 10, 2}), Event::kNone) << "nothing happens after the goal";
}

TEST(GoalSequence, AViaPointWithoutProgressIsSkipped) {
  km::GoalSequence s({{10, 0, 2}, {0, 10, 2}}, options(10));
  s.update(0.0, {0, 0, 2});
  s.update(4.0, {6, 0, 2});  // progress
  // Stuck 4 m short (an obstacle the planner cannot pass): small wobbles are no progress.
  EXPECT_EQ(s.update(10.0, {5.8, 0.1, 2}), Event::kNone);
  EXPECT_EQ(s.update(13.9, {6.2, 0, 2}), Event::kNone);
  EXPECT_EQ(s.update(14.1, {6.1, 0, 2}), Event::kViaSkipped);
  EXPECT_EQ(s.index(), 1u);
  EXPECT_EQ(s.outcomes()[0].state, State::kSkipped);
  EXPECT_NEAR(s.outcomes()[0].estimate_distance_m, 3.9, 1e-9);
  EXPECT_EQ(s.skipped(), 1);
  EXPECT_NE(s.describe_problem().find("via point 1"), std::string::npos) << s.describe_problem();
  // The next leg starts its own clock.
  EXPECT_EQ(s.update(20.0, {6.1, 0, 2}), Event::kNone);
}

TEST(GoalSequence, ADetourAwayFromTheTargetIsProgress) {
  // Around a long wall: 40 s flying away from the via point and back, never hovering.
  km::GoalSequence s({{10, 0, 2}, {0, 10, 2}}, options(10));
  s.update(0.0, {0, 0, 2});
  for (int k = 1; k <= 40; ++k) ASSERT_EQ(s.update(k, {0, -1.0 * k, 2}), Event::kNone) << k;
  EXPECT_EQ(s.index(), 0u);
  EXPECT_EQ(s.update(41.0, {9.5, 0, 2}), Event::kViaReached);
}

TEST(GoalSequence, AnEstimateAtTheGoalThatTheScorerDoesNotConfirmStalls) {
  // The drifted estimate says "arrived"; the true position is elsewhere, so no one calls
  // goal_reached(). The mission must end with a reason, not hover to its time budget.
  km::GoalSequence s({{5, 0, 2}}, options(10));
  s.update(0.0, {0, 0, 2});
  s.update(3.0, {4.9, 0, 2});
  EXPECT_EQ(s.update(12.0, {5.0, 0.05, 2}), Event::kNone);
  EXPECT_EQ(s.update(13.1, {5.0, 0.0, 2}), Event::kGoalStalled);
  EXPECT_TRUE(s.stalled());
  EXPECT_NE(s.describe_problem().find("no progress toward the goal"), std::string::npos);
  EXPECT_EQ(s.update(14.0, {5, 0, 2}), Event::kNone) << "a stall is final";
}

TEST(GoalSequence, TimeoutZeroNeverGivesUp) {
  km::GoalSequence s({{10, 0, 2}, {0, 10, 2}}, options(0));
  s.update(0.0, {0, 0, 2});
  EXPECT_EQ(s.update(1e6, {0, 0, 2}), Event::kNone);
  EXPECT_EQ(s.index(), 0u);
}

TEST(GoalSequence, NonFiniteEstimatesOrTimesDecideNothing) {
  km::GoalSequence s({{10, 0, 2}, {0, 10, 2}}, options(10));
  s.update(0.0, {0, 0, 2});
  // Past the timeout, but the estimate (or the time) carries no information: no skip.
  EXPECT_EQ(s.update(20.0, {NAN, 0, 2}), Event::kNone);
  EXPECT_EQ(s.update(NAN, {0, 0, 2}), Event::kNone);
  EXPECT_EQ(s.index(), 0u);
  EXPECT_EQ(s.update(20.0, {0, 0, 2}), Event::kViaSkipped) << "a finite one past the timeout does decide";
}

TEST(GoalSequence, TheProblemListsTheStallAndEverySkippedViaPoint) {
  km::GoalSequence s({{10, 0, 2}, {20, 0, 2}, {30, 0, 2}}, options(5));
  s.update(0.0, {0, 0, 2});
  EXPECT_EQ(s.update(6.0, {0, 0, 2}), Event::kViaSkipped);
  EXPECT_EQ(s.update(12.0, {0, 0, 2}), Event::kViaSkipped);
  EXPECT_EQ(s.update(18.0, {0, 0, 2}), Event::kGoalStalled);
  const std::string p = s.describe_problem();
  EXPECT_EQ(p.find("no progress toward the goal"), 0u) << p;
  EXPECT_NE(p.find("via point 1"), std::string::npos) << p;
  EXPECT_NE(p.find("via point 2"), std::string::npos) << p;
  EXPECT_EQ(s.skipped(), 2);
}

TEST(GoalSequence, BadTargetsAndOptionsAreRefused) {
  EXPECT_THROW(km::GoalSequence({}, options()), std::invalid_argument);
  EXPECT_THROW(km::GoalSequence({{0, NAN, 0}}, options()), std::invalid_argument);
  km::GoalSequenceOptions bad = options();
  bad.tolerance_m = 0;
  EXPECT_THROW(km::GoalSequence({{1, 0, 0}}, bad), std::invalid_argument);
  bad = options();
  bad.no_progress_timeout_s = -1;
  EXPECT_THROW(km::GoalSequence({{1, 0, 0}}, bad), std::invalid_argument);
  bad = options();
  bad.min_progress_m = 0;
  EXPECT_THROW(km::GoalSequence({{1, 0, 0}}, bad), std::invalid_argument);
}
