// The map CLI on the real FR-079 map: info --json, convert round trip, render, exit codes.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

namespace {

namespace fs = std::filesystem;
const char* kRealMap = "../shared/data/octomap/geb079.bt";

struct CliResult {
  int code;
  std::string out;
};

CliResult run(const std::string& args) {
  const std::string cmd = std::string(std::getenv("KESTREL_BIN")) + " " + args + " 2>/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

class MapCli : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* bin = std::getenv("KESTREL_BIN");
    if (!bin || !fs::exists(bin)) GTEST_SKIP() << "KESTREL_BIN not built";
    if (!fs::exists(kRealMap)) GTEST_SKIP() << kRealMap << " not present";
    dir_ = fs::temp_directory_path() / ("kestrel_map_cli_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  fs::path dir_;
};

TEST_F(MapCli, InfoConvertRender) {
  const CliResult info = run(std::string("map info ") + kRealMap + " --json");
  ASSERT_EQ(info.code, 0);
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_DOUBLE_EQ(j["resolution_m"].get<double>(), 0.08);
  EXPECT_EQ(j["leaves"].get<size_t>(), j["occupied_leaves"].get<size_t>() + j["free_leaves"].get<size_t>());
  const std::string ot = (dir_ / "m.ot").string(), bt = (dir_ / "m.bt").string(), png = (dir_ / "m.png").string();
  ASSERT_EQ(run("map convert " + std::string(kRealMap) + " " + ot).code, 0);
  ASSERT_EQ(run("map convert " + ot + " " + bt).code, 0);
  std::ifstream a(kRealMap, std::ios::binary), b(bt, std::ios::binary);
  EXPECT_TRUE(std::equal(std::istreambuf_iterator<char>(a), {}, std::istreambuf_iterator<char>(b)));
  const std::string path = (dir_ / "path.csv").string();
  std::ofstream(path) << "x,y,z\n0,0,1\n10,0,1\n20,2,1\n";
  const CliResult render = run(std::string("map render ") + kRealMap + " --out " + png + " --path " + path + " --json");
  ASSERT_EQ(render.code, 0);
  EXPECT_EQ(nlohmann::json::parse(render.out)["path_points"].get<int>(), 3);
  EXPECT_GT(fs::file_size(png), 10000u);
}

TEST_F(MapCli, BadInputExitCodes) {
  EXPECT_EQ(run("map info " + (dir_ / "missing.bt").string()).code, 3);
  const std::string bad_path = (dir_ / "bad.csv").string();
  std::ofstream(bad_path) << "x,y,z\n0,0,nan\n";
  EXPECT_EQ(run(std::string("map render ") + kRealMap + " --out " + (dir_ / "x.png").string() + " --path " + bad_path).code,
            3);
  EXPECT_EQ(run(std::string("map render ") + kRealMap).code, 2);             // --out missing
  EXPECT_EQ(run(std::string("map info ") + kRealMap + " --bogus").code, 2);  // unknown option
  EXPECT_EQ(run(std::string("map convert ") + kRealMap + " out.txt").code, 3);
}

}  // namespace
