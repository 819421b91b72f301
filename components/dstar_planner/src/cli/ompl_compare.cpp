#include "ompl_compare.h"

#include <chrono>

#include "bench_util.h"
#include "kestrel/dstar_planner/grid.h"
#include "kestrel/dstar_planner/smoothing.h"

#if defined(KESTREL_HAVE_OMPL)
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/informedtrees/BITstar.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>
#endif

namespace kestrel::planning::bench {

#if defined(KESTREL_HAVE_OMPL)

bool ompl_available() { return true; }

nlohmann::json run_ompl(const PlanningGrid& grid, const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                        const std::string& planner_name, double budget_s, int trials, double check_step_m,
                        unsigned seed) {
  namespace ob = ompl::base;
  namespace og = ompl::geometric;
  static bool seeded = false;
  if (!seeded) {  // OMPL allows one seed per process, before its first RNG
    ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
    ompl::RNG::setSeed(seed);
    seeded = true;
  }
  const CellBox& b = grid.bounds();
  const double res = grid.resolution();
  auto space = std::make_shared<ob::RealVectorStateSpace>(3);
  ob::RealVectorBounds bounds(3);
  const int lo[3] = {b.lo.x, b.lo.y, b.lo.z};
  for (int k = 0; k < 3; ++k) {
    bounds.setLow(k, lo[k] * res);
    bounds.setHigh(k, (lo[k] + b.size[k]) * res - 1e-6);
  }
  space->setBounds(bounds);
  std::vector<double> lengths, times;
  int solved = 0, exact = 0;
  for (int trial = 0; trial < trials; ++trial) {
    og::SimpleSetup ss(space);
    // Same validity as the grid planner: the state's cell is inside the grid and not blocked.
    ss.setStateValidityChecker([&grid](const ob::State* s) {
      const auto* v = s->as<ob::RealVectorStateSpace::StateType>();
      return point_clear(grid, Eigen::Vector3d(v->values[0], v->values[1], v->values[2]));
    });
    auto si = ss.getSpaceInformation();
    si->setStateValidityCheckingResolution(check_step_m / space->getMaximumExtent());
    ob::ScopedState<> s(space), g(space);
    for (int k = 0; k < 3; ++k) { s[k] = start[k]; g[k] = goal[k]; }
    ss.setStartAndGoalStates(s, g, res / 2);
    ss.getProblemDefinition()->setOptimizationObjective(std::make_shared<ob::PathLengthOptimizationObjective>(si));
    if (planner_name == "bitstar") ss.setPlanner(std::make_shared<og::BITstar>(si));
    else ss.setPlanner(std::make_shared<og::RRTstar>(si));
    const auto t0 = std::chrono::steady_clock::now();
    const ob::PlannerStatus st = ss.solve(budget_s);
    times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (st == ob::PlannerStatus::EXACT_SOLUTION || st == ob::PlannerStatus::APPROXIMATE_SOLUTION) {
      if (st == ob::PlannerStatus::EXACT_SOLUTION) {
        ++exact;
        lengths.push_back(ss.getSolutionPath().length());
      }
      ++solved;
    }
  }
  nlohmann::json j;
  j["planner"] = planner_name;
  j["budget_ms"] = budget_s * 1000.0;
  j["trials"] = trials;
  j["solved"] = solved;
  j["exact"] = exact;
  j["median_length_m"] = lengths.empty() ? nlohmann::json(nullptr) : nlohmann::json(median(lengths));
  j["best_length_m"] =
      lengths.empty() ? nlohmann::json(nullptr) : nlohmann::json(*std::min_element(lengths.begin(), lengths.end()));
  j["median_ms"] = median(times);
  return j;
}

#else

bool ompl_available() { return false; }
nlohmann::json run_ompl(const PlanningGrid&, const Eigen::Vector3d&, const Eigen::Vector3d&, const std::string&, double,
                        int, double, unsigned) {
  return {{"skipped", "built without OMPL"}};
}

#endif

}  // namespace kestrel::planning::bench
