#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "kestrel/common/error.h"
#include "kestrel/graph_slam/graph_slam.h"
#include "kestrel/graph_slam/synthetic.h"
#include "slam_test_util.h"

using namespace kestrel;
using namespace kestrel::graph_slam;

using namespace kestrel::graph_slam::testing;

TEST(GraphSlam, SaveLoadRelocaliseFromNonOriginStart) {
  SyntheticWorldOptions w;
  w.laps = 1.0;
  w.max_features = 200;
  const SyntheticSequence first = make_synthetic_sequence(w);
  const auto path = temp("kestrel_slam_map.bin");
  {
    GraphSlam slam(options_for(w));
    for (const auto& kf : first.keyframes) slam.process(kf);
    slam.save(path);
  }
  GraphSlam loaded = GraphSlam::load(path, options_for(w));
  EXPECT_EQ(loaded.num_nodes(), first.keyframes.size());
  EXPECT_FALSE(loaded.localized());
  // Second session: same world, new odometry frame starting far from the origin.
  SyntheticWorldOptions w2 = w;
  w2.seed = 1;  // same landmarks (same seed) ...
  w2.laps = 0.5;
  SyntheticSequence second = make_synthetic_sequence(w2);
  Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();
  offset.translation() = Eigen::Vector3d(100, -50, 3);
  offset.linear() = Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  int localized_at = -1;
  double err = 1e9;
  for (size_t i = 0; i < second.keyframes.size(); ++i) {
    Keyframe kf = second.keyframes[i];
    kf.T_odom_base = offset * kf.T_odom_base;
    const SlamOutput o = loaded.process(kf);
    if (o.localized && localized_at < 0) {
      localized_at = static_cast<int>(i);
      err = (o.T_map_base.translation() - second.ground_truth[i].T_world_body.translation()).norm();
    }
  }
  ASSERT_GE(localized_at, 0) << "never relocalised";
  EXPECT_LT(err, 1.0);
  EXPECT_LT(localized_at, 30);
  std::filesystem::remove(path);
}

TEST(GraphSlam, MapFileErrorsAreInputErrors) {
  GraphSlam slam = short_run(0.2);
  const auto path = temp("kestrel_slam_bad.bin");
  slam.save(path);
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  auto write = [&](const std::string& b) { std::ofstream(path, std::ios::binary) << b; };
  auto expect_field = [&](const std::string& field) {
    try {
      GraphSlam::load(path);
      ADD_FAILURE() << "no InputError for " << field;
    } catch (const InputError& e) {
      EXPECT_EQ(e.field(), field) << e.what();
    }
  };
  write(bytes.substr(0, bytes.size() / 2));
  expect_field("payload");
  std::string corrupt = bytes;
  corrupt[bytes.size() / 2] ^= 0x5a;
  write(corrupt);
  expect_field("checksum");
  std::string version = bytes;
  version[8] = 9;
  write(version);
  expect_field("version");
  write("NOTAMAP!xxxxxxxxxxxxxxxxxxxxxxxx");
  expect_field("magic");
  write(bytes);
  EXPECT_NO_THROW(GraphSlam::load(path));
  std::filesystem::remove(path);
}

TEST(GraphSlam, BadKeyframesAreInputErrors) {
  GraphSlam slam;
  Keyframe kf;
  kf.T_odom_base.translation().x() = std::nan("");
  EXPECT_THROW(slam.process(kf), InputError);
  Keyframe mismatch;
  mismatch.keypoints.resize(3);
  mismatch.descriptors = cv::Mat(2, 64, CV_32F, cv::Scalar(0));
  mismatch.points_camera.resize(3);
  EXPECT_THROW(slam.process(mismatch), InputError);
}

TEST(GraphSlam, StatisticsCsvRoundTripAndPlot) {
  std::vector<Keyframe> keyframes;
  GraphSlam slam = short_run(0.3, &keyframes);
  const auto csv = temp("kestrel_slam_stats.csv"), png = temp("kestrel_slam_stats.png");
  slam.write_statistics_csv(csv);
  const auto back = read_statistics_csv(csv);
  ASSERT_EQ(back.size(), keyframes.size());
  EXPECT_EQ(back[5].features, slam.statistics()[5].features);
  EXPECT_TRUE(back[5].in_dictionary);
  plot_statistics(back, png);
  EXPECT_GT(std::filesystem::file_size(png), 1000u);
  std::ofstream(csv) << "node,stamp,features\n1,2\n";
  EXPECT_THROW(read_statistics_csv(csv), InputError);
  std::filesystem::remove(csv);
  std::filesystem::remove(png);
}
