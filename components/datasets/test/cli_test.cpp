// `kestrel dataset info/check/convert` end to end through the built CLI (KESTREL_BIN, set by
// kestrel_test); skipped when the binary has not been built.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace kestrel::datasets {
namespace {

using testing::TempDir;

struct Result {
  int exit_code;
  std::string out;
};

Result run_cli(const std::string& args, const TempDir& tmp) {
  const char* bin = std::getenv("KESTREL_BIN");
  const std::string out_file = tmp / "stdout.txt";
  const std::string cmd = std::string(bin) + " " + args + " > " + out_file + " 2> " + (tmp / "stderr.txt");
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, testing::read_file(out_file)};
}

class DatasetCli : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* bin = std::getenv("KESTREL_BIN");
    if (!bin || !std::filesystem::exists(bin)) GTEST_SKIP() << "kestrel CLI not built (KESTREL_BIN)";
    KESTREL_REQUIRE_EUROC();
  }
  TempDir tmp_;
};

TEST_F(DatasetCli, InfoJsonOnTheRealExcerpt) {
  const Result r = run_cli("dataset info " + testing::kEurocDir + " --json --gt " + testing::kEurocDir +
                               "/groundtruth/V1_01_easy_vicon2gt_tum.txt",
                           tmp_);
  ASSERT_EQ(r.exit_code, 0);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["format"], "euroc");
  EXPECT_EQ(j["frames"]["paired"], 95);
  EXPECT_EQ(j["frames"]["missing_files"], 4);
  EXPECT_EQ(j["resolution"][0], 752);
  EXPECT_NEAR(j["calibration"]["baseline_m"].get<double>(), 0.110, 0.002);
  EXPECT_TRUE(j["ground_truth"]["covers_images"].get<bool>());
}

TEST_F(DatasetCli, CheckFindsACorruptFrameAndExitsWith3) {
  const std::string copy = tmp_ / "seq";
  testing::copy_euroc_subset(copy, 3);
  EXPECT_EQ(run_cli("dataset check " + copy, tmp_).exit_code, 0);
  const std::string bad = testing::euroc_image(copy, "cam1", 1);
  testing::write_file(bad, "\x89PNG\r\n\x1a\n garbage");
  const Result r = run_cli("dataset check " + copy + " --json", tmp_);
  EXPECT_EQ(r.exit_code, 3);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["frames_read"], 2);
  ASSERT_EQ(j["problems"].size(), 1u);
  EXPECT_NE(j["problems"][0].get<std::string>().find(bad), std::string::npos);
  EXPECT_FALSE(j["ok"].get<bool>());
  EXPECT_EQ(run_cli("dataset check " + (tmp_ / "nowhere"), tmp_).exit_code, 3);
  EXPECT_EQ(run_cli("dataset check", tmp_).exit_code, 2);
}

TEST_F(DatasetCli, ConvertWritesAReadableEurocCopy) {
  const std::string out = tmp_ / "converted";
  const Result r = run_cli("dataset convert " + testing::kEurocDir + " --frames 3 --out " + out + " --json", tmp_);
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_EQ(nlohmann::json::parse(r.out)["frames_written"], 3);
  EXPECT_EQ(run_cli("dataset check " + out + " --strict", tmp_).exit_code, 0);
}

}  // namespace
}  // namespace kestrel::datasets
