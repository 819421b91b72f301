#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "kestrel/common/error.h"
#include "kestrel/stereo_sim/world.h"

using namespace kestrel::sim;
using Eigen::Vector3d;

namespace {

const char* kSimpleWorld = R"(name: simple
seed: 3
ground: {height: 0.0, material: grass}
objects:
  - {type: box, name: cube, center: [5.0, 0.0, 1.0], size: [2.0, 2.0, 2.0]}
  - {type: tree, name: tree, position: [0.0, 8.0], trunk_radius: 0.2, trunk_height: 2.0, crown_radius: 1.0, crown_height: 3.0}
people:
  - {name: walker, waypoints: [[0, -4], [4, -4], [4, -8], [0, -8]], speed: 1.4}
start: [0.0, 0.0, 1.0]
goal: [10.0, 0.0, 2.0]
)";

std::string error_of(const std::string& yaml) {
  try {
    World::parse(yaml, "bad.yaml");
  } catch (const kestrel::InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(World, ParsesObjectsPeopleAndBounds) {
  const World w = World::parse(kSimpleWorld, "simple.yaml");
  EXPECT_EQ(w.name(), "simple");
  ASSERT_EQ(w.objects().size(), 2u);
  EXPECT_EQ(w.static_primitives().size(), 3u);  // cube + trunk + crown
  ASSERT_EQ(w.people().size(), 1u);
  EXPECT_NEAR(w.people()[0].speed, 1.4, 1e-12);
  const Eigen::AlignedBox3d b = w.bounds();
  EXPECT_NEAR(b.max().x(), 10.0, 1e-9);   // the goal
  EXPECT_NEAR(b.max().y(), 9.0, 1e-6);    // the tree crown
  EXPECT_NEAR(b.min().y(), -8.25, 1e-9);  // the walker's loop + radius
  EXPECT_NEAR(b.min().z(), 0.0, 1e-12);
}

TEST(World, YamlErrorsNameFileLineAndKey) {
  const std::string base = "name: x\nobjects:\n  - {type: box, center: [1, 2, 1], size: [1, 1, 1]}\n";
  std::string e = error_of("name: x\ncolour: red\n");
  EXPECT_NE(e.find("bad.yaml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("colour"), std::string::npos) << e;
  e = error_of(base + "  - {type: box, center: [1, 2, 1], size: [1, 1, 1], colr: 1}\n");
  EXPECT_NE(e.find("bad.yaml:4"), std::string::npos) << e;
  EXPECT_NE(e.find("objects[1].colr"), std::string::npos) << e;
  e = error_of("name: x\nobjects:\n  - type: pole\n    position: [1, 1]\n    radius: thick\n");
  EXPECT_NE(e.find("bad.yaml:5"), std::string::npos) << e;
  EXPECT_NE(e.find("radius"), std::string::npos) << e;
  e = error_of("name: x\nobjects:\n  - type: pole\n    position: [1, 1]\n    height: .nan\n");
  EXPECT_NE(e.find("bad.yaml:5"), std::string::npos) << e;
  EXPECT_NE(e.find("finite"), std::string::npos) << e;
  e = error_of("name: x\nstart: [1, .nan, 2]\n");
  EXPECT_NE(e.find("bad.yaml:2"), std::string::npos) << e;
  e = error_of(base + "  - {type: box, center: [1, 2, 1], size: [1, 1, 1], material: plutonium}\n");
  EXPECT_NE(e.find("plutonium"), std::string::npos) << e;
  e = error_of("name: x\npeople:\n  - {waypoints: [[0, 0], [1, .nan]]}\n");
  EXPECT_NE(e.find("bad.yaml:3"), std::string::npos) << e;
  e = error_of("name: x\ntrajectory:\n  waypoints:\n    - [0, 0, 1]\n    - [1, 0]\n");
  EXPECT_NE(e.find("bad.yaml:5"), std::string::npos) << e;
  e = error_of("name: x\nobjects:\n  - {type: spaceship, center: [0, 0, 0]}\n");
  EXPECT_NE(e.find("spaceship"), std::string::npos) << e;
  e = error_of("name: [unclosed\n");
  EXPECT_NE(e.find("bad.yaml"), std::string::npos) << e;
  EXPECT_NE(error_of("materials:\n  shiny: {pattern: mirror}\n").find("mirror"), std::string::npos);
  EXPECT_THROW(World::load("/nonexistent/world.yaml"), kestrel::InputError);
}

TEST(World, PersonWalksTheLoopAtConstantSpeed) {
  const World w = World::parse(kSimpleWorld, "simple.yaml");
  const Person& p = w.people()[0];
  EXPECT_NEAR(p.loop_length(), 16.0, 1e-12);
  EXPECT_TRUE(p.position(0.0).isApprox(Eigen::Vector2d(0, -4)));
  EXPECT_NEAR((p.position(1.0) - Eigen::Vector2d(1.4, -4)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((p.position(4.0) - Eigen::Vector2d(4, -5.6)).norm(), 0.0, 1e-12);  // 5.6 m: round the corner
  EXPECT_NEAR((p.position(16.0 / 1.4 + 1.0) - p.position(1.0)).norm(), 0.0, 1e-9);  // periodic
  // The ground-truth queries follow the person.
  const double t = 2.0;
  const Eigen::Vector2d xy = p.position(t);
  EXPECT_TRUE(w.occupied(Vector3d(xy.x(), xy.y(), 1.0), t));
  EXPECT_FALSE(w.occupied(Vector3d(xy.x(), xy.y(), 1.0), t + 3.0));
  EXPECT_NEAR(w.distance_to_nearest_surface(Vector3d(xy.x() + 1.0, xy.y(), 1.0), t), 0.75, 1e-9);
}

TEST(World, OccupancyAndDistanceQueriesMatchGeometry) {
  const World w = World::parse(kSimpleWorld, "simple.yaml");
  EXPECT_TRUE(w.occupied(Vector3d(5, 0, 1)));
  EXPECT_FALSE(w.occupied(Vector3d(3.9, 0, 1)));
  EXPECT_TRUE(w.occupied(Vector3d(20, 20, -0.1)));  // below ground
  EXPECT_NEAR(w.distance_to_nearest_surface(Vector3d(2, 0, 1)), 1.0, 1e-12);  // cube face at x = 4 vs ground 1.0
  EXPECT_NEAR(w.distance_to_nearest_surface(Vector3d(2, 0, 1.5)), 1.5, 1e-12);
  EXPECT_NEAR(w.distance_to_nearest_surface(Vector3d(5, 0, 1.5)), 0.5, 1e-12);  // inside: to the top face
  EXPECT_NEAR(w.signed_distance(Vector3d(5, 0, 1.5)), -0.5, 1e-12);
  EXPECT_NEAR(w.distance_to_nearest_surface(Vector3d(0, 8, 5.5)), 1.5, 1e-9);  // above the crown (top at 4)
  const auto hit = w.raycast(Vector3d(0, 0, 1), Vector3d(1, 0, 0));
  ASSERT_TRUE(hit.has_value());
  EXPECT_NEAR(*hit, 4.0, 1e-12);
  const auto ground = w.raycast(Vector3d(0, 0, 2), Vector3d(0, 0, -1));
  ASSERT_TRUE(ground.has_value());
  EXPECT_NEAR(*ground, 2.0, 1e-12);
  EXPECT_FALSE(w.raycast(Vector3d(0, 0, 1), Vector3d(0, 0, 1)).has_value());
}


TEST(World, TrajectoryFileLoadsAndReportsErrors) {
  const std::string path = testing::TempDir() + "kestrel_sim_traj.yaml";
  {
    std::ofstream out(path);
    out << "speed: 2.0\nloop: true\nwaypoints:\n  - [0, 0, 1]\n  - [10, 0, 1]\n  - [10, 10, 1]\n";
  }
  const TrajectorySpec spec = load_trajectory_file(path);
  ASSERT_EQ(spec.waypoints.size(), 3u);
  EXPECT_TRUE(spec.loop);
  EXPECT_DOUBLE_EQ(spec.speed, 2.0);
  {
    std::ofstream out(path);
    out << "speed: 2.0\nwaypoints:\n  - [0, 0, 1]\n  - [10, 0, 1]\nsped: 3\n";
  }
  try {
    load_trajectory_file(path);
    FAIL() << "unknown key accepted";
  } catch (const kestrel::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path + ":5"), std::string::npos) << e.what();
  }
  std::remove(path.c_str());
  EXPECT_THROW(load_trajectory_file(path), kestrel::InputError);
}
