#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "kestrel/common/error.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/stereo_sim/image_io.h"
#include "kestrel/stereo_sim/sequence_writer.h"

using namespace kestrel::sim;
using kestrel::StereoCalibration;
namespace fs = std::filesystem;

namespace {
fs::path temp_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("kestrel_sim_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

std::vector<std::string> lines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}
}  // namespace

TEST(ImageIo, PfmRoundTripBottomToTopAndErrors) {
  const fs::path dir = temp_dir("pfm");
  cv::Mat depth(3, 4, CV_32FC1);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) depth.at<float>(r, c) = 10.0f * r + c + 0.25f;
  depth.at<float>(0, 0) = INFINITY;
  write_pfm((dir / "d.pfm").string(), depth);
  {
    // Header "Pf\n4 3\n-1.0\n", then the BOTTOM row first.
    std::ifstream in(dir / "d.pfm", std::ios::binary);
    std::string magic, scale;
    int w, h;
    in >> magic >> w >> h >> scale;
    in.get();
    float first;
    in.read(reinterpret_cast<char*>(&first), 4);
    EXPECT_EQ(magic, "Pf");
    EXPECT_EQ(scale, "-1.0");
    EXPECT_FLOAT_EQ(first, 20.25f);
  }
  const cv::Mat back = read_pfm((dir / "d.pfm").string());
  cv::Mat same;
  cv::compare(back, depth, same, cv::CMP_EQ);
  EXPECT_EQ(cv::countNonZero(same), 12);
  // Truncated file -> InputError naming the file.
  fs::resize_file(dir / "d.pfm", fs::file_size(dir / "d.pfm") - 5);
  try {
    read_pfm((dir / "d.pfm").string());
    FAIL();
  } catch (const kestrel::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("d.pfm"), std::string::npos);
  }
  const cv::Mat mm = depth_to_mm16(depth);
  EXPECT_EQ(mm.at<uint16_t>(0, 0), 0);  // sky
  EXPECT_EQ(mm.at<uint16_t>(1, 2), 12250);
  fs::remove_all(dir);
}

TEST(Sequence, WritesEurocLayout) {
  const char* yaml = R"(name: seq
ground: {height: 0.0, material: grass}
objects:
  - {type: wall, center: [8.0, 0.0, 2.0], size: [0.5, 20.0, 4.0], material: bricks}
)";
  const World world = World::parse(yaml, "seq.yaml");
  const StereoCalibration calib = default_sim_calibration(64, 48);
  StereoRenderer renderer(world, calib);
  TrajectorySpec spec;
  spec.waypoints = {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 1)};
  spec.speed = 1.0;
  const ScriptedTrajectory traj(spec);
  const fs::path dir = temp_dir("seq");
  SequenceOptions opt;
  opt.rate_hz = 10.0;
  const SequenceSummary s = write_euroc_sequence(traj, renderer, dir.string(), opt);
  EXPECT_EQ(s.frames, 11u);
  const auto cam0 = lines(dir / "mav0/cam0/data.csv");
  ASSERT_EQ(cam0.size(), 12u);
  EXPECT_EQ(cam0[0], "#timestamp [ns],filename");
  EXPECT_EQ(cam0[1], "1000000000,1000000000.png");
  EXPECT_EQ(cam0[2], "1100000000,1100000000.png");
  EXPECT_EQ(lines(dir / "mav0/cam1/data.csv"), cam0);
  const cv::Mat img = cv::imread((dir / "mav0/cam1/data/1100000000.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(img.type(), CV_8UC1);
  EXPECT_EQ(img.cols, 64);
  // sensor.yaml: OpenCV-style "%YAML:1.0" header (yaml-cpp cannot parse it; skip that line).
  for (const char* cam : {"cam0", "cam1"}) {
    auto l = lines(dir / "mav0" / cam / "sensor.yaml");
    ASSERT_FALSE(l.empty());
    EXPECT_EQ(l[0], "%YAML:1.0");
    std::string body;
    for (size_t i = 1; i < l.size(); ++i) body += l[i] + "\n";
    const YAML::Node n = YAML::Load(body);
    EXPECT_EQ(n["T_BS"]["rows"].as<int>(), 4);
    const auto data = n["T_BS"]["data"].as<std::vector<double>>();
    ASSERT_EQ(data.size(), 16u);
    // T_BS maps optical (sensor) coordinates into the body frame: optical z = body x.
    EXPECT_EQ(data[2], 1.0);
    EXPECT_EQ(data[3 + 4], std::string(cam) == "cam0" ? 0.0 : -calib.baseline_m);
    const auto intr = n["intrinsics"].as<std::vector<double>>();
    ASSERT_EQ(intr.size(), 4u);
    EXPECT_DOUBLE_EQ(intr[0], calib.fx);
    EXPECT_EQ(n["resolution"].as<std::vector<int>>(), (std::vector<int>{64, 48}));
    EXPECT_EQ(n["distortion_model"].as<std::string>(), "radial-tangential");
    EXPECT_EQ(n["rate_hz"].as<double>(), 10.0);
  }
  const auto gt = lines(dir / "mav0/state_groundtruth_estimate0/data.csv");
  ASSERT_EQ(gt.size(), 12u);
  EXPECT_EQ(gt[0].rfind("#timestamp, p_RS_R_x [m]", 0), 0u);
  const kestrel::Trajectory euroc =
      kestrel::read_trajectory((dir / "mav0/state_groundtruth_estimate0/data.csv").string(), kestrel::TrajectoryFormat::kEuroc);
  const kestrel::Trajectory tum = kestrel::read_trajectory((dir / "groundtruth.tum").string(), kestrel::TrajectoryFormat::kTum);
  ASSERT_EQ(euroc.size(), 11u);
  ASSERT_EQ(tum.size(), 11u);
  EXPECT_NEAR(tum[10].T_world_body.translation().x(), 1.0, 1e-6);
  EXPECT_NEAR(euroc[5].T_world_body.translation().x(), traj.position(0.5).x(), 1e-6);
  EXPECT_NEAR(tum[1].t, 1.1, 1e-9);
  const kestrel::StereoCalibration back = kestrel::StereoCalibration::load((dir / "calib.yaml").string());
  EXPECT_DOUBLE_EQ(back.baseline_m, calib.baseline_m);
  fs::remove_all(dir);
}
