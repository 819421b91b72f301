// StereoSequence on the real EuRoC excerpt: frame list, rectification quality, bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "kestrel/common/error.h"
#include "kestrel/features/features.h"
#include "kestrel/features/matching.h"
#include "kestrel/features/stereo_sequence.h"
#include "test_data.h"

namespace kf = kestrel::features;
namespace fs = std::filesystem;
using kf::test::have;
using kf::test::kData;

TEST(StereoSequence, EurocExcerptIsRectifiedRowAligned) {
  if (!have("euroc-V1_01-micro/mav0")) GTEST_SKIP() << "EuRoC excerpt missing";
  const auto seq = kf::StereoSequence::open(kData + "euroc-V1_01-micro", "euroc");
  EXPECT_EQ(seq.size(), 95u) << "frames with both images present";
  const auto& c = seq.rectified();
  EXPECT_NEAR(c.baseline_m, 0.110, 0.005);
  EXPECT_GT(c.fx, 300);
  const auto f = seq.frame(0);
  ASSERT_EQ(f.left.type(), CV_8UC1);
  EXPECT_NEAR(f.t, 1403715273.262143, 1e-5);
  // After rectification, unconstrained SURF matches left<->right have |dy| < 1 px (median).
  kf::FeatureExtractor ex(kf::FeatureOptions{});
  const auto l = ex.process(f.left), r = ex.process(f.right);
  const auto m = kf::match_brute_force(l, r);
  ASSERT_GT(m.size(), 50u);
  std::vector<float> dy;
  for (const auto& x : m) dy.push_back(std::fabs(l.keypoints[x.query].pt.y - r.keypoints[x.train].pt.y));
  std::nth_element(dy.begin(), dy.begin() + dy.size() / 2, dy.end());
  EXPECT_LT(dy[dy.size() / 2], 0.7f);
}

TEST(StereoSequence, BadLayoutsThrowInputErrorNamingTheFile) {
  const fs::path tmp = fs::temp_directory_path() / "kestrel_vo_seq_test";
  fs::remove_all(tmp);
  fs::create_directories(tmp / "mav0" / "cam0");
  fs::create_directories(tmp / "mav0" / "cam1");
  std::ofstream(tmp / "mav0" / "cam0" / "data.csv") << "#timestamp,filename\nabc,1.png\n";
  std::ofstream(tmp / "mav0" / "cam1" / "data.csv") << "#timestamp,filename\n";
  try {
    kf::StereoSequence::open(tmp.string(), "euroc");
    FAIL() << "expected InputError";
  } catch (const kestrel::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cam0/data.csv"), std::string::npos) << e.what();
    EXPECT_EQ(e.field(), "timestamp");
  }
  // Listed image that is corrupt.
  fs::create_directories(tmp / "mav0" / "cam0" / "data");
  fs::create_directories(tmp / "mav0" / "cam1" / "data");
  std::ofstream(tmp / "mav0" / "cam0" / "data.csv") << "1,1.png\n";
  std::ofstream(tmp / "mav0" / "cam1" / "data.csv") << "1,1.png\n";
  std::ofstream(tmp / "mav0" / "cam0" / "data" / "1.png") << "not a png";
  std::ofstream(tmp / "mav0" / "cam1" / "data" / "1.png") << "not a png";
  std::ofstream(tmp / "mav0" / "cam0" / "sensor.yaml") << "%YAML:1.0\nintrinsics: [1, 2, 3]\n";
  EXPECT_THROW(kf::StereoSequence::open(tmp.string(), "euroc"), kestrel::InputError);
  if (have("euroc-V1_01-micro/mav0")) {
    fs::copy_file(kData + "euroc-V1_01-micro/mav0/cam0/sensor.yaml", tmp / "mav0" / "cam0" / "sensor.yaml",
                  fs::copy_options::overwrite_existing);
    fs::copy_file(kData + "euroc-V1_01-micro/mav0/cam1/sensor.yaml", tmp / "mav0" / "cam1" / "sensor.yaml");
    const auto seq = kf::StereoSequence::open(tmp.string(), "euroc");
    ASSERT_EQ(seq.size(), 1u);
    try {
      seq.frame(0);
      FAIL() << "expected InputError";
    } catch (const kestrel::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("1.png"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(kf::StereoSequence::open(tmp.string(), "kitti"), kestrel::InputError);
  fs::remove_all(tmp);
}
