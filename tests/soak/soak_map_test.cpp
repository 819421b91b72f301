// The soak's clearance finding (issue 11), as a regression test without DDS or wall-clock timing.
//
// In the soak (launch/soak_pipeline.yaml) every return leg passed the thin tilted wing plates of
// experiment1's iron structure ("radar", 0.06 m thick, top edge at z = 2.92 m) 0.36-0.89 m away,
// although the planner keeps 1.4 m from what the map holds and the vehicle stayed within 0.12 m of a
// fresh PATH_VALID path: the map did not hold the wing. Seen nearly edge-on from the flight
// altitude, the plate fills part of a 0.1 m voxel and few pixels, so most rays through those voxels
// pass it. With the mapper's defaults the boosted "dynamic clearing" miss (-2.0 log-odds, meant for
// people walking away) erased it in two grazing frames (map saves during the soak: 12, then 3, then
// 0 of the 72 wing voxels within 1 m of the close pass occupied), and a voxel carved down to the
// default clamp (-2.0) needed three hits to come back.
//
// The fix is in the mapper (dynamic clearing with hit memory, docs/mapping.md) and in the planner
// (obstacle hold, docs/planning.md): the soak runs the mapper's default sensor model and dynamic
// clearing, and this test requires that it does; the planner's hold comes from the soak's launch
// file or the planner's default, with the replayed frame times as the delta stamps.
//
// This test replays the true poses of such a flight (tests/soak/data/radar_pass_flight.csv, the
// `trajectory.csv` of a 3-minute soak run with the old default mapper settings) through the soak's
// own camera, stereo depth and mapper settings, read from launch/soak_pipeline.yaml, feeds every map
// delta to a planner with the soak planner's resolution and safety radius, and requires the replayed
// positions that are closer than the mission's pass limit to a true obstacle to be blocked in the
// grid as it stands at that frame: on such a map no valid plan can lead the vehicle there.
// Deterministic: same frames, same map. Measured: 96 of 104 open with the session-4 rule
// (dynamic_clear_max_hits: 0), 6 with the hit memory (t 32.1-32.7 s, the first approach of the first
// return leg: wing voxels hit in 7-10 updates, each hit undone by the next see-through update, so
// they flicker), 0 with the planner's 2 s obstacle hold (1 s: 2; tests/soak/README.md).
// The recorded 10-minute flights (CTest soak_map_test_soak_10min_flight / _s5_flight, label long,
// $KESTREL_SOAK_FLIGHT) also allow 0: the first needs the mapper's confident hits (19 of 64 open
// without, where voxels hit in 12-255 updates on earlier legs were erased by ~20 edge-on updates).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "soak_replay.h"

namespace kestrel::test {
namespace {

TEST(SoakMap, ThinStructuresTheSoakFliesPastStayInThePlannersMap) {
  // $KESTREL_SOAK_FLIGHT: another recorded flight (a soak run's trajectory.csv) to judge mapper
  // settings on, e.g. data/soak_10min_flight.csv; the default is the regression case.
  const char* flight_env = std::getenv("KESTREL_SOAK_FLIGHT");
  const std::string flight_path = flight_env && *flight_env ? flight_env : kSoakFlight;
  if (!std::ifstream(kSoakLaunch) || !std::ifstream(kSoakFlight)) GTEST_SKIP() << "run from the repository root";
  SoakReplay replay;
  // The sensor model and dynamic clearing must be the mapper's defaults (what every other launch
  // file runs).
  for (const char* key : {"prob_hit", "prob_miss", "clamping_min", "clamping_max", "occupancy_threshold",
                          "dynamic_clear_log_odds", "dynamic_clear_core_radius", "dynamic_clear_max_hits",
                          "dynamic_clear_floor_hits", "dynamic_clear_confident_hits"})
    ASSERT_FALSE(replay.mapper_parameters().has(key)) << kSoakLaunch << " overrides the mapper's " << key
                                                      << ": this test checks the mapper's defaults";
  const double pass_limit_m = replay.pass_limit_m();
  const octomap_mapper::MapperOptions& mapper_options = replay.mapper().options();
  const planning::GridOptions& grid_options = replay.planner().grid().options();

  // Each pose is checked against the grid as it stands once that pose's frame is in: the plan that
  // led the vehicle there was made on no more than that.
  const std::vector<FlightSample> flight = read_flight(flight_path);
  size_t close = 0, open = 0;
  double worst = INFINITY;
  for (const FlightSample& s : flight) {
    replay.step(s);
    const Eigen::Vector3d p = s.T_map_body.translation();
    const double c = obstacle_clearance(replay.world(), p);
    if (c >= pass_limit_m) continue;
    ++close;
    if (replay.blocked(p)) continue;
    ++open;
    worst = std::min(worst, c);
    std::printf("open in the planner's grid: (%.2f, %.2f, %.2f) at t %.1f s, %.2f m from a true obstacle\n", p.x(),
                p.y(), p.z(), s.t_s, c);
  }
  std::printf("%zu replayed frames; %zu flown positions closer than %.2f m to a true obstacle, %zu of them open "
              "in the planner's grid (mapper: dynamic_clear_log_odds %.2f, max_hits %d, floor_hits %d, "
              "confident_hits %d, clamping_min %.4f, prob_miss %.2f; planner: obstacle hold %.2f s)\n",
              flight.size(), close, pass_limit_m, open, mapper_options.dynamic_clear_log_odds,
              mapper_options.dynamic_clear_max_hits, mapper_options.dynamic_clear_floor_hits,
              mapper_options.dynamic_clear_confident_hits,
              mapper_options.clamping_min, mapper_options.prob_miss, grid_options.obstacle_hold_s);
  ASSERT_GT(close, 0u) << flight_path << " no longer passes close to an obstacle: the test would check nothing";
  // The recorded 3-minute flight leaves none open (see the top); any other flight is judged as
  // strictly (data/soak_10min_flight.csv: tests/soak/README.md).
  const size_t allowed = 0;
  EXPECT_LE(open, allowed) << "the map lost obstacles the flight passed within " << worst
                           << " m of: a planner on it routes paths there (safety radius " << grid_options.safety_radius
                           << " m)";
}

}  // namespace
}  // namespace kestrel::test
