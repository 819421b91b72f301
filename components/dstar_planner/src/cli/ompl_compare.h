// OMPL comparison on a real map for `kestrel bench planner` (built only when OMPL is found).
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include <Eigen/Core>

namespace kestrel::planning {
class PlanningGrid;
namespace bench {

/// Plans start->goal with OMPL `planner_name` ("rrtstar" or "bitstar") `trials` times with a
/// wall-time budget of `budget_s`, validity = the same inflated PlanningGrid (cell not blocked),
/// motions checked every `check_step_m`. Returns {planner, budget_ms, trials, solved, exact,
/// median_length_m, best_length_m, median_ms}.
nlohmann::json run_ompl(const PlanningGrid& grid, const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                        const std::string& planner_name, double budget_s, int trials, double check_step_m,
                        unsigned seed);
bool ompl_available();

}  // namespace bench
}  // namespace kestrel::planning
