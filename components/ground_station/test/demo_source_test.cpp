// DemoSource: discovery grows, the planner avoids what it has discovered, goals are clamped.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "kestrel/ground_station/demo_source.h"

using namespace kestrel::ground;
namespace fs = std::filesystem;

TEST(DemoSource, MapGrowsAndTheVehicleFollowsAPlannedPath) {
  const fs::path root = fs::temp_directory_path() / ("kestrel_demo_test_" + std::to_string(::getpid()));
  fs::create_directories(root);
  std::ofstream(root / "index.html") << "<html></html>";
  Options o;
  o.port = 0;
  o.bind_address = "127.0.0.1";
  o.web_root = root.string();
  GroundServer server(o);
  server.start();
  DemoSource demo;
  EXPECT_GT(demo.world_voxels(), 20000u);
  const Vec3 start = demo.position();
  size_t last = 0;
  for (int i = 0; i < 200; ++i) {  // 10 s of simulated flight at 20 Hz
    demo.step(0.05, server);
    EXPECT_GE(demo.discovered_voxels(), last);
    last = demo.discovered_voxels();
  }
  const ServerState s = server.state();
  EXPECT_EQ(s.voxels, demo.discovered_voxels());
  EXPECT_GT(s.voxels, 500u);
  EXPECT_LT(s.voxels, demo.world_voxels());
  EXPECT_GT(s.smoothed_path_points, 2u);
  EXPECT_GT(s.raw_path_points, 2u);
  EXPECT_GT(s.trajectory_points, 10u);
  const Vec3 now = demo.position();
  EXPECT_GT(std::hypot(now.x - start.x, now.y - start.y), 5.0);  // it flew (2 m/s for 10 s)
  // A user goal outside the world is clamped inside it and becomes the new target.
  demo.set_goal(1000, -1000, 50);
  for (int i = 0; i < 700; ++i) demo.step(0.05, server);  // 35 s at 2 m/s: enough to fly there
  EXPECT_GT(demo.position().x, 15.0);
  EXPECT_LT(demo.position().y, -15.0);
  EXPECT_LE(demo.position().z, 6.0);
  ASSERT_FALSE(server.received_goals().size());  // set_goal() is the source's API, not a browser goal
  server.stop();
  fs::remove_all(root);
}
