#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "kestrel/common/error.h"
#include "kestrel/common/stereo_calibration.h"
#include "kestrel/common/trajectory_io.h"

namespace kestrel {
namespace {

std::string temp_path(const std::string& name) { return ::testing::TempDir() + "/" + name; }

TEST(StereoCalibration, RoundTripAndProjections) {
  StereoCalibration c;
  c.fx = 420;
  c.fy = 421;
  c.baseline_m = 0.23;
  c.fill_rectified_projections();
  const std::string path = temp_path("calib.yaml");
  c.save(path);
  const StereoCalibration r = StereoCalibration::load(path);
  EXPECT_DOUBLE_EQ(r.fx, 420);
  EXPECT_DOUBLE_EQ(r.baseline_m, 0.23);
  EXPECT_DOUBLE_EQ(r.right.P[3], -420 * 0.23);
  EXPECT_NEAR(r.depth_at_disparity(r.disparity_at_depth(3.0)), 3.0, 1e-12);
}

TEST(StereoCalibration, BadFilesNameTheField) {
  auto err = [](const std::string& yaml) {
    try {
      StereoCalibration::parse(yaml, "c.yaml");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(err("width: 640\nheight: 480\nfx: 400\nfy: 400\ncx: 320\ncy: 240\n").find("baseline: missing"),
            std::string::npos);
  EXPECT_NE(err("width: 640\nheight: 480\nfx: .nan\nfy: 400\ncx: 320\ncy: 240\nbaseline: 0.1\n").find("fx"),
            std::string::npos);
  const std::string wrong_k =
      "width: 640\nheight: 480\nfx: 400\nfy: 400\ncx: 320\ncy: 240\nbaseline: 0.1\nrectified: false\n"
      "left: {K: [1, 2, 3]}\nright: {K: [1, 0, 0, 0, 1, 0, 0, 0, 1]}\n";
  EXPECT_NE(err(wrong_k).find("left.K: expected 9 numbers, got 3"), std::string::npos) << err(wrong_k);
}

TEST(TrajectoryIo, TumRoundTrip) {
  Trajectory t(3);
  for (int i = 0; i < 3; ++i) {
    t[i].t = 1.5 + i;
    t[i].T_world_body = Eigen::Translation3d(i, 2 * i, -i) * Eigen::AngleAxisd(0.3 * i, Eigen::Vector3d::UnitZ());
  }
  const std::string path = temp_path("t.tum");
  write_trajectory(path, t, TrajectoryFormat::kTum);
  const Trajectory r = read_trajectory(path, TrajectoryFormat::kTum);
  ASSERT_EQ(r.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r[i].t, t[i].t, 1e-9);
    EXPECT_TRUE(r[i].T_world_body.isApprox(t[i].T_world_body, 1e-8));
  }
}

TEST(TrajectoryIo, MalformedRowNamesLine) {
  const std::string path = temp_path("bad.tum");
  std::ofstream(path) << "# header\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n";
  try {
    read_trajectory(path, TrajectoryFormat::kTum);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 3);
  }
}

TEST(TrajectoryIo, ReadsRealKittiAndTumFiles) {
  const std::string kitti = "../shared/data/evo/KITTI_00_gt.txt";
  if (!std::ifstream(kitti)) GTEST_SKIP() << "shared data not present";
  const Trajectory k = read_trajectory(kitti, TrajectoryFormat::kKitti);
  EXPECT_GT(k.size(), 4000u);
}

}  // namespace
}  // namespace kestrel
