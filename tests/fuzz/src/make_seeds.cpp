// Writes the generated part of the seed corpus (tests/fuzz/corpus/<name>/gen_*) with Kestrel's
// own writers, so the seeds are valid by construction:
//   build-fuzzreplay/bin/fuzz_make_seeds tests/fuzz/corpus
// Prefix bytes follow each target's selector convention (see the fuzz_*.cpp file comments).
#include <cstdint>
#include <cstring>
#include <iterator>
#include <unistd.h>
#include <fstream>
#include <string>
#include <vector>

#include "kestrel/common/stereo_calibration.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/octomap_mapper/octree_delta.h"
#include "kestrel/recorder/mcap.h"
#include "kestrel/rt/cdr.h"
#include "kestrel/rt/msgs.h"

namespace {

std::string g_root;

void put(const std::string& name, const std::string& file, const std::string& bytes) {
  std::ofstream out(g_root + "/" + name + "/" + file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}
std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}
std::string bytes_of(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }

}  // namespace

int main(int argc, char** argv) {
  namespace om = kestrel::octomap_mapper;
  using kestrel::rt::TopicType;
  if (argc != 2) return 2;
  g_root = argv[1];
  const std::string tmp = "/tmp/kestrel_make_seeds_" + std::to_string(getpid());

  // calibration: rectified model and one with raw cameras.
  kestrel::StereoCalibration calib;
  calib.fill_rectified_projections();
  put("calibration", "gen_rectified.yaml", calib.to_yaml());
  calib.rectified = false;
  calib.has_raw = true;
  calib.left.D = {-0.28, 0.07, 0.0002, 0.00002};
  calib.right.D = {-0.28, 0.07, -0.0001, 0.0, 0.01};
  calib.T_left_to_right = {-0.11, 0.0, 0.0};
  put("calibration", "gen_raw.yaml", calib.to_yaml());

  // trajectory: the same 3 poses in each format (first byte = format: 0 TUM, 1 KITTI, 2 EuRoC).
  kestrel::Trajectory traj;
  for (int i = 0; i < 3; ++i) {
    kestrel::StampedPose p;
    p.t = 1403715273.0 + 0.05 * i;
    p.T_world_body.translation() = Eigen::Vector3d(0.1 * i, -0.2 * i, 1.0);
    p.T_world_body.linear() = Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    traj.push_back(p);
  }
  const char* names[] = {"gen_tum", "gen_kitti", "gen_euroc"};
  const kestrel::TrajectoryFormat formats[] = {kestrel::TrajectoryFormat::kTum, kestrel::TrajectoryFormat::kKitti,
                                               kestrel::TrajectoryFormat::kEuroc};
  for (int f = 0; f < 3; ++f) {
    kestrel::write_trajectory(tmp + ".traj", traj, formats[f]);
    put("trajectory", names[f], std::string(1, static_cast<char>(f)) + slurp(tmp + ".traj"));
  }

  // octree_delta: a delta (selector 0) and snapshots (selector 1 = exact, 3 = binary).
  octomap::OcTree tree(0.1);
  for (int i = 0; i < 20; ++i) tree.updateNode(octomap::point3d(0.1f * i, 0.05f * i, 0.3f), i % 3 != 0);
  om::OctreeDelta delta;
  delta.sequence = 7;
  delta.resolution = 0.1;
  for (int i = 0; i < 5; ++i) {
    om::LeafRecord r;
    r.key = tree.coordToKey(octomap::point3d(0.1f * i, 0.2f, 0.3f));
    r.log_odds = 0.4f * (i - 2);
    delta.records.push_back(r);
  }
  put("octree_delta", "gen_delta", std::string(1, '\0') + bytes_of(om::encode_delta(delta)));
  delta.requires_snapshot = true;
  delta.records.clear();
  put("octree_delta", "gen_delta_resync", std::string(1, '\0') + bytes_of(om::encode_delta(delta)));
  for (bool binary : {false, true}) {
    const om::OctreeSnapshot snap = om::make_snapshot(tree, 3, binary);
    std::string res(sizeof(double), '\0');
    std::memcpy(&res[0], &snap.resolution, sizeof(double));
    put("octree_delta", binary ? "gen_snapshot_binary" : "gen_snapshot_exact",
        std::string(1, static_cast<char>(binary ? 3 : 1)) + res + snap.data);
  }

  // cdr: selector = index into fuzz_cdr.cpp's type table.
  {
    auto image = kestrel::rt::make_message<sensor_msgs_msg_dds__Image_>();
    kestrel::rt::set_string(image->header.frame_id, "camera_left_optical_frame");
    kestrel::rt::set_string(image->encoding, "mono8");
    image->width = 4;
    image->height = 2;
    image->step = 4;
    const uint8_t px[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    kestrel::rt::assign_sequence(image->data, px, 8);
    put("cdr", "gen_image", std::string(1, '\0') +
        bytes_of(kestrel::rt::serialize_cdr(TopicType<sensor_msgs_msg_dds__Image_>::descriptor(), image.get())));
    auto info = kestrel::rt::make_message<sensor_msgs_msg_dds__CameraInfo_>();
    kestrel::rt::set_string(info->header.frame_id, "camera_left_optical_frame");
    kestrel::rt::set_string(info->distortion_model, "plumb_bob");
    put("cdr", "gen_camera_info", std::string(1, '\1') +
        bytes_of(kestrel::rt::serialize_cdr(TopicType<sensor_msgs_msg_dds__CameraInfo_>::descriptor(), info.get())));
    auto path = kestrel::rt::make_message<nav_msgs_msg_dds__Path_>();
    kestrel::rt::set_string(path->header.frame_id, "map");
    kestrel::rt::resize_sequence(path->poses, 2);
    for (uint32_t i = 0; i < 2; ++i) kestrel::rt::set_string(path->poses._buffer[i].header.frame_id, "map");
    put("cdr", "gen_path", std::string(1, '\3') +
        bytes_of(kestrel::rt::serialize_cdr(TopicType<nav_msgs_msg_dds__Path_>::descriptor(), path.get())));
  }

  // mcap: small files written by McapWriter (zstd chunks, plain chunks, unchunked).
  for (int variant = 0; variant < 3; ++variant) {
    kestrel::mcap::WriterOptions opt;
    opt.compression = variant == 0 ? kestrel::mcap::Compression::kZstd : kestrel::mcap::Compression::kNone;
    opt.chunk_size = variant == 2 ? 0 : 64;
    {
      kestrel::mcap::McapWriter w(tmp + ".mcap", opt);
      const uint16_t schema = w.add_schema("std_msgs/msg/String", "ros2msg", std::string("string data"));
      const uint16_t a = w.add_channel(schema, "/chatter", "cdr");
      const uint16_t b = w.add_channel(0, "/raw", "cdr", {{"k", "v"}});
      for (uint64_t i = 0; i < 6; ++i) {
        const std::vector<uint8_t> msg = {0, 1, 0, 0, 2, 0, 0, 0, 'x', 0, static_cast<uint8_t>(i)};
        w.write(i % 2 ? a : b, 1000 * (6 - i), 1000 * i, msg.data(), msg.size());
      }
      w.add_metadata("meta", {{"a", "b"}});
      w.close();
    }
    const char* mnames[] = {"gen_zstd.mcap", "gen_plain.mcap", "gen_unchunked.mcap"};
    put("mcap", mnames[variant], slurp(tmp + ".mcap"));
  }
  std::remove((tmp + ".mcap").c_str());
  std::remove((tmp + ".traj").c_str());
  return 0;
}
