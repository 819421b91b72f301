// End-to-end checks of the CLI commands through the built `kestrel` binary (KESTREL_BIN).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

namespace {

struct CliRun {
  int exit_code = -1;
  std::string out;
};

CliRun run(const std::string& args) {
  CliRun r;
  const char* bin = std::getenv("KESTREL_BIN");
  FILE* p = popen((std::string(bin) + " " + args + " 2>/dev/null").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

bool have_binary() {
  const char* bin = std::getenv("KESTREL_BIN");
  return bin && std::ifstream(bin).good();
}

}  // namespace

TEST(PlanCli, PlansOnTheRealMapAndWritesCsv) {
  if (!have_binary()) GTEST_SKIP() << "KESTREL_BIN not built";
  const std::string map = "../shared/data/octomap/geb079.bt";
  if (!std::ifstream(map)) GTEST_SKIP() << "missing " << map;
  const std::string csv = ::testing::TempDir() + "plan_cli.csv";
  const CliRun r = run("plan --map " + map + " --start -5,0,1 --goal 25,0,1 --radius 0.3 --out " + csv + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "path_valid");
  EXPECT_GT(j["length_m"].get<double>(), 29.0);
  EXPECT_GT(j["expansions"].get<int>(), 0);
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "x,y,z");
  int rows = 0;
  double x, y, z;
  char c1, c2;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    ASSERT_TRUE(ss >> x >> c1 >> y >> c2 >> z) << line;
    ++rows;
  }
  EXPECT_EQ(rows, j["waypoints"].get<int>());
  std::remove(csv.c_str());
}

TEST(PlanCli, ExitCodesForBadInputAndUsage) {
  if (!have_binary()) GTEST_SKIP() << "KESTREL_BIN not built";
  const std::string junk = ::testing::TempDir() + "junk_cli.bt";
  std::ofstream(junk) << "not an octree";
  EXPECT_EQ(run("plan --map " + junk + " --start 0,0,0 --goal 1,1,1 --out /dev/null").exit_code, 3);
  EXPECT_EQ(run("plan --map " + junk + " --start 0,0 --goal 1,1,1 --out /dev/null").exit_code, 2);
  EXPECT_EQ(run("plan --map " + junk + " --start 0,0,0 --goal 1,1,1 --out /dev/null --unknown maybe").exit_code, 2);
  std::remove(junk.c_str());
}

TEST(BenchMovingAiCli, SmallRunMatchesEverything) {
  if (!have_binary()) GTEST_SKIP() << "KESTREL_BIN not built";
  const std::string d = "../shared/data/movingai-3d/";
  if (!std::ifstream(d + "Simple.3dmap")) GTEST_SKIP() << "missing Moving AI data";
  const CliRun r = run("bench movingai " + d + "Simple.3dmap " + d + "Simple.3dmap.3dscen --count 30 --search both --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["all_match"].get<bool>());
  EXPECT_EQ(j["astar"]["matched"], 30);
  EXPECT_EQ(j["dstar_lite"]["matched"], 30);
}
