// The octomap_mapper component end to end: a `kestrel launch` process maps synthetic clouds published
// from this process over DDS; a replica built here from /map/snapshot + /map/delta must equal the
// tree `kestrel map save` writes and the autosave written at shutdown, leaf by leaf.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <mutex>
#include <thread>

#include "kestrel/octomap_mapper/fast_integrator.h"
#include "kestrel/octomap_mapper/map_io.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/convert.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/subscription.h"
#include "map_messages.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

using namespace kestrel::octomap_mapper;
using Cloud = sensor_msgs_msg_dds__PointCloud2_;
using Odometry = nav_msgs_msg_dds__Odometry_;
using Stats = kestrel_msg_dds__ComponentStats_;

int64_t stamp_of(int frame) { return 1'000'000'000LL + frame * 100'000'000LL; }

// A wall 4 m ahead of the camera (optical frame: z forward), 2 m x 1 m, 5 cm grid.
std::vector<Eigen::Vector3f> wall_points() {
  std::vector<Eigen::Vector3f> p;
  for (float x = -1.0f; x <= 1.0f; x += 0.05f)
    for (float y = -0.5f; y <= 0.5f; y += 0.05f) p.emplace_back(x, y, 4.0f);
  return p;
}
// Sky pixels above the wall: directions only.
std::vector<Eigen::Vector3f> sky_rays() {
  std::vector<Eigen::Vector3f> r;
  for (float x = -0.5f; x <= 0.5f; x += 0.1f) r.push_back(Eigen::Vector3f(x, -1.0f, 2.0f).normalized());
  return r;
}

class MapperPeer {
 public:
  explicit MapperPeer(rt::Context& ctx, rt::Qos cloud_qos = rt::Qos::sensor())
      : strand_("replica", ctx.participant()),
        points_(ctx, "rt/stereo/points", cloud_qos),
        rays_(ctx, "rt/stereo/free_rays", cloud_qos),
        odom_(ctx, "rt/odom", rt::Qos::state()) {
    snapshots_ = std::make_unique<rt::Subscription<SnapshotMsg>>(
        ctx, "rt/map/snapshot", rt::Qos::map(), &strand_, [this](const rt::MessagePtr<SnapshotMsg>& m) {
          std::lock_guard<std::mutex> l(mutex_);
          replica_.on_snapshot(*m);
        });
    deltas_ = std::make_unique<rt::Subscription<DeltaMsg>>(
        ctx, "rt/map/delta", rt::Qos::log(), &strand_, [this](const rt::MessagePtr<DeltaMsg>& m) {
          std::lock_guard<std::mutex> l(mutex_);
          replica_.on_delta(*m);
        });
    stats_ = std::make_unique<rt::Subscription<Stats>>(
        ctx, "rt/kestrel/stats", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<Stats>& m) {
          if (rt::get_string(m->type) != "octomap_mapper") return;
          std::lock_guard<std::mutex> l(mutex_);
          last_stats_ = m;
        });
  }
  ~MapperPeer() {
    snapshots_.reset();
    deltas_.reset();
    stats_.reset();
    strand_.drain();
    strand_.stop();
  }

  // Points alone, no pose or free rays (a rogue publisher on /stereo/points).
  void publish_points(const rt::MessagePtr<Cloud>& points) { points_.publish(points); }
  void publish_frame(int frame, const std::vector<Eigen::Vector3f>& points, bool dense = true) {
    auto p = rt::make_message<Cloud>();
    rt::fill_cloud_xyz(*p, points, stamp_of(frame), "camera_left_optical_frame");
    p->is_dense = dense;
    publish_frame(frame, p);
  }
  void publish_frame(int frame, const rt::MessagePtr<Cloud>& points,
                     const std::vector<Eigen::Vector3f>& rays = sky_rays()) {
    // Body moves 0.1 m left per frame and yaws 2 degrees.
    Eigen::Isometry3d T_odom_base = Eigen::Isometry3d::Identity();
    T_odom_base.translation() = Eigen::Vector3d(0.0, 0.1 * frame, 1.0);
    T_odom_base.linear() = Eigen::AngleAxisd(frame * 2.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    auto odom = rt::make_message<Odometry>();
    rt::fill_header(odom->header, stamp_of(frame), "odom");
    rt::set_string(odom->child_frame_id, "base_link");
    rt::fill_pose(odom->pose.pose, T_odom_base);
    odom_.publish(odom);
    points_.publish(points);
    auto r = rt::make_message<Cloud>();
    rt::fill_cloud_xyz(*r, rays, stamp_of(frame), "camera_left_optical_frame");
    rays_.publish(r);
  }

  bool wait_connected(double s) {
    return points_.wait_for_remote_subscribers(1, s) && rays_.wait_for_remote_subscribers(1, s) &&
           odom_.wait_for_remote_subscribers(1, s);
  }
  template <class F>
  auto locked(F f) {
    std::lock_guard<std::mutex> l(mutex_);
    return f(replica_, last_stats_);
  }

 private:
  rt::Strand strand_;
  rt::Publisher<Cloud> points_, rays_;
  rt::Publisher<Odometry> odom_;
  std::mutex mutex_;
  TopicMapReplica replica_;
  rt::MessagePtr<Stats> last_stats_;
  std::unique_ptr<rt::Subscription<SnapshotMsg>> snapshots_;
  std::unique_ptr<rt::Subscription<DeltaMsg>> deltas_;
  std::unique_ptr<rt::Subscription<Stats>> stats_;
};

bool replica_at(MapperPeer& peer, uint64_t sequence, double timeout_s) {
  return eventually(
      [&] { return peer.locked([&](TopicMapReplica& r, auto&) { return r.synced() && r.sequence() == sequence; }); },
      timeout_s);
}

void expect_same_as_file(MapperPeer& peer, const std::string& path) {
  const auto saved = load_map(path);
  peer.locked([&](TopicMapReplica& r, auto&) {
    if (!r.tree()) {
      ADD_FAILURE() << "replica has no tree";
      return 0;
    }
    std::string why;
    EXPECT_TRUE(trees_identical(*r.tree(), *saved, &why)) << path << ": " << why;
    EXPECT_GT(saved->getNumLeafNodes(), 100u);
    return 0;
  });
}

void print_stats(MapperPeer& peer) {
  peer.locked([](TopicMapReplica&, rt::MessagePtr<Stats>& s) {
    if (!s) return 0;
    std::printf("mapper status: %s\n", rt::get_string(s->status).c_str());
    for (uint32_t i = 0; i < s->timings._length; ++i) {
      const auto& t = s->timings._buffer[i];
      std::printf("timing %-14s n=%llu median %.2f ms p95 %.2f ms max %.2f ms\n", rt::get_string(t.name).c_str(),
                  static_cast<unsigned long long>(t.count), t.median_ms, t.p95_ms, t.max_ms);
    }
    return 0;
  });
}

// `kestrel launch` of one mapper at 0.1 m / 7 m with an hour-long snapshot period (so only the
// state-0 snapshot exists) plus `parameters` (YAML flow-map entries).
Child launch_mapper(const std::string& dir, const std::string& parameters) {
  write_file(dir + "/mapper.yaml",
             "processes:\n  - name: mapper\n    components:\n      - type: octomap_mapper\n        name: mapper\n"
             "        parameters: {resolution: 0.1, max_range: 7.0, threads: 1, snapshot_period_s: 3600,\n"
             "                     match_timeout_s: 5.0, " + parameters + "}\n");
  return spawn({kestrel_bin(), "launch", dir + "/mapper.yaml"}, dir + "/launch.log");
}

// Root cause of the former known bug (replica with more nodes than the saved map on an idle
// machine): `kestrel map save` saved the latest *periodic* snapshot, which on a fast machine was
// still a few deltas older than the state the replica had reached. map save now joins as a
// late replica (snapshot + transient-local deltas). The snapshot period here is an hour, so only
// the state-0 snapshot exists: every check below depends on the delta stream being exact.
TEST(MapperComponent, ReplicaOverDdsEqualsSavedMapSurvivesBadInputAndAutosaves) {
  const std::string dir = test_dir("map-it");
  const std::string autosave = dir + "/autosave.ot";
  Child launcher = launch_mapper(dir, "autosave_path: \"" + autosave + "\", autosave_period_s: 3600");
  rt::Context ctx;
  MapperPeer peer(ctx);
  ASSERT_TRUE(peer.wait_connected(30)) << read_file(launcher.log_path);
  ASSERT_TRUE(replica_at(peer, 0, 20)) << "initial snapshot (state 0)\n" << read_file(launcher.log_path);

  const int kFrames = 8;
  for (int i = 1; i <= kFrames; ++i) {
    peer.publish_frame(i, wall_points());
    std::this_thread::sleep_for(std::chrono::milliseconds(150));  // best-effort clouds: don't flood
  }
  ASSERT_TRUE(replica_at(peer, kFrames, 30)) << read_file(launcher.log_path);
  const size_t deltas = peer.locked([](TopicMapReplica& r, auto&) { return r.deltas_applied(); });
  EXPECT_GE(deltas, 1u) << "the replica should follow deltas, not only snapshots";
  std::printf("replica: %zu deltas applied, %zu snapshots\n", deltas,
              peer.locked([](TopicMapReplica& r, auto&) { return r.snapshots_applied(); }));

  // `kestrel map save` writes exactly the replica's tree.
  std::string out;
  ASSERT_EQ(run({kestrel_bin(), "map", "save", dir + "/saved.ot", "--timeout", "20"}, &out, 40), 0) << out;
  expect_same_as_file(peer, dir + "/saved.ot");
  ASSERT_EQ(run({kestrel_bin(), "map", "save", dir + "/saved.bt", "--json"}, &out, 40), 0) << out;
  EXPECT_NE(out.find("\"sequence\": " + std::to_string(kFrames)), std::string::npos) << out;
  EXPECT_GT(load_map(dir + "/saved.bt")->getNumLeafNodes(), 0u);

  // A late joiner (snapshot of state 0 + the transient-local delta history) reaches the newest
  // state and equals the replica that followed from the start. The time is printed, not asserted
  // (docs/mapping.md has the measured values; acceptance: < 1 s).
  {
    rt::Strand strand("late", ctx.participant());
    std::mutex m;
    TopicMapReplica late;
    const auto t0 = std::chrono::steady_clock::now();
    double got_s = -1;
    auto note = [&] {
      if (got_s < 0 && late.synced() && late.sequence() == static_cast<uint64_t>(kFrames))
        got_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    };
    {
      rt::Subscription<SnapshotMsg> snaps(ctx, "rt/map/snapshot", rt::Qos::map(), &strand,
                                          [&](const rt::MessagePtr<SnapshotMsg>& s) {
                                            std::lock_guard<std::mutex> l(m);
                                            late.on_snapshot(*s);
                                            note();
                                          });
      rt::Subscription<DeltaMsg> deltas(ctx, "rt/map/delta", rt::Qos::log(), &strand,
                                        [&](const rt::MessagePtr<DeltaMsg>& d) {
                                          std::lock_guard<std::mutex> l(m);
                                          late.on_delta(*d);
                                          note();
                                        });
      ASSERT_TRUE(eventually([&] { std::lock_guard<std::mutex> l(m); return got_s >= 0; }, 10))
          << "late joiner never reached state " << kFrames;
      strand.drain();
    }
    strand.stop();
    std::lock_guard<std::mutex> l(m);
    EXPECT_EQ(late.snapshots_applied(), 1u);
    EXPECT_EQ(late.deltas_applied(), static_cast<size_t>(kFrames));
    peer.locked([&](TopicMapReplica& r, auto&) {
      std::string why;
      EXPECT_TRUE(trees_identical(*late.tree(), *r.tree(), &why)) << why;
      return 0;
    });
    std::printf("late joiner reached state %d (1 snapshot + %zu deltas) after %.3f s\n", kFrames,
                late.deltas_applied(), got_s);
  }

  // Bad input: NaN points in an is_dense cloud, a cloud without z. Both dropped, the process lives on.
  std::vector<Eigen::Vector3f> nan_wall = wall_points();
  nan_wall[3] = Eigen::Vector3f(std::nanf(""), 0.f, 1.f);
  peer.publish_frame(kFrames + 1, nan_wall, /*dense=*/true);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  auto no_z = rt::make_message<Cloud>();
  rt::fill_cloud_xyz(*no_z, wall_points(), stamp_of(kFrames + 2), "camera_left_optical_frame");
  rt::set_string(no_z->fields._buffer[2].name, "intensity");
  peer.publish_frame(kFrames + 2, no_z);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  peer.publish_frame(kFrames + 3, wall_points());
  const bool rejected = eventually(
      [&] {
        return peer.locked([](TopicMapReplica&, rt::MessagePtr<Stats>& s) {
          return s && rt::get_string(s->status).find("rejected 2") != std::string::npos;
        });
      },
      10);
  EXPECT_TRUE(rejected) << read_file(launcher.log_path);
  ASSERT_TRUE(replica_at(peer, kFrames + 1, 20)) << "the good frame after the bad ones is mapped\n"
                                                 << read_file(launcher.log_path);
  EXPECT_EQ(wait_exit(launcher, 0.01), -1) << "the mapper must still be running";
  EXPECT_NE(read_file(launcher.log_path).find("non-finite points in an is_dense cloud"), std::string::npos)
      << read_file(launcher.log_path);

  print_stats(peer);

  // SIGINT -> shutdown() autosaves the final map, identical to the replica.
  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0) << read_file(launcher.log_path);
  expect_same_as_file(peer, autosave);
}

// 320x240 frames (wall pixels at 4 m, top third sky rays), as stereo_depth would publish them: the
// replica still equals the saved map; the printed timings are the numbers in docs/mapping.md.
TEST(MapperComponent, QvgaFramesReplicaEqualsSavedMap) {
  const std::string dir = test_dir("map-it") + "/qvga";
  std::string out;
  run({"/bin/mkdir", "-p", dir}, &out);
  write_file(dir + "/mapper.yaml",
             "processes:\n  - name: mapper\n    components:\n      - type: octomap_mapper\n        name: mapper\n"
             "        parameters: {snapshot_period_s: 1.0}\n");
  Child launcher = spawn({kestrel_bin(), "launch", dir + "/mapper.yaml"}, dir + "/launch.log");
  rt::Context ctx;
  MapperPeer peer(ctx);
  ASSERT_TRUE(peer.wait_connected(30)) << read_file(launcher.log_path);
  ASSERT_TRUE(replica_at(peer, 0, 20)) << read_file(launcher.log_path);
  const double f = 300.0, cx = 160.0, cy = 120.0;
  std::vector<Eigen::Vector3f> wall, sky;
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) {
      const Eigen::Vector3f d(static_cast<float>((u - cx) / f), static_cast<float>((v - cy) / f), 1.0f);
      if (v < 80) sky.push_back(d.normalized());
      else wall.push_back(d * 4.0f);
    }
  const int kFrames = 6;
  for (int i = 1; i <= kFrames; ++i) {
    auto p = rt::make_message<Cloud>();
    rt::fill_cloud_xyz(*p, wall, stamp_of(i), "camera_left_optical_frame");
    peer.publish_frame(i, p, sky);
    std::this_thread::sleep_for(std::chrono::milliseconds(400));
  }
  // Large best-effort clouds may be lost on a loaded machine: compare whatever state was reached.
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const uint64_t seq = peer.locked([](TopicMapReplica& r, auto&) { return r.sequence(); });
  EXPECT_GE(seq, 1u);
  ASSERT_EQ(run({kestrel_bin(), "map", "save", dir + "/saved.ot", "--json"}, &out, 40), 0) << out;
  std::printf("%s\n", out.c_str());
  const auto at = out.find("\"sequence\": ");
  ASSERT_NE(at, std::string::npos) << out;
  const uint64_t saved_seq = std::strtoull(out.c_str() + at + 12, nullptr, 10);
  EXPECT_EQ(saved_seq, seq);
  ASSERT_TRUE(replica_at(peer, saved_seq, 5));
  expect_same_as_file(peer, dir + "/saved.ot");
  std::printf("QVGA: %llu of %d frames mapped (%zu wall points + %zu sky rays each)\n",
              static_cast<unsigned long long>(seq), kFrames, wall.size(), sky.size());
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // next stats message
  print_stats(peer);
  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0) << read_file(launcher.log_path);
}

bool status_has(MapperPeer& peer, const std::string& needle, double timeout_s) {
  return eventually(
      [&] {
        return peer.locked([&](TopicMapReplica&, rt::MessagePtr<Stats>& s) {
          return s && rt::get_string(s->status).find(needle) != std::string::npos;
        });
      },
      timeout_s);
}

std::string status_of(MapperPeer& peer) {
  return peer.locked([](TopicMapReplica&, rt::MessagePtr<Stats>& s) { return s ? rt::get_string(s->status) : ""; });
}

// A rogue publisher on the mapper's inputs (docs/reliability.md "bad input"): this process's
// participant runs the shipped loopback config minus MaxSampleSize, so it can send anything;
// the mapper runs the shipped config. Refused: a cloud above max_points, a cloud whose declared
// size disagrees with its data, a re-sent (duplicate) frame. Dropped by DDS before reassembly: a
// 36 MB cloud above MaxSampleSize (32 MiB). Integrated: frames arriving out of order. The map
// does not change while the bad input arrives, and the autosave equals the replica at the end.
// Clouds are reliable here (input_qos keep_all): a best-effort sample could also be lost on the
// way, and Cyclone logs its oversize drop only for reliable writers (docs/reliability.md).
TEST(MapperComponent, RoguePublisherOversizedInconsistentAndDuplicateCloudsLeaveTheMapIntact) {
  const std::string dir = test_dir("map-it");
  const std::string autosave = dir + "/autosave.ot";
  Child launcher = launch_mapper(
      dir, "max_points: 20000, stamp_window: 4, input_qos: keep_all, autosave_path: \"" + autosave + "\"");
  KillAtExit guard{launcher};
  rt::ContextOptions rogue;
  rogue.domain_id = std::atoi(std::getenv("KESTREL_DOMAIN_ID"));
  rogue.dds_config = cyclone_config_without_sample_limit();
  rt::Context ctx(rogue);
  MapperPeer peer(ctx, rt::Qos::keep_all());
  ASSERT_TRUE(peer.wait_connected(30)) << read_file(launcher.log_path);
  ASSERT_TRUE(replica_at(peer, 0, 20)) << read_file(launcher.log_path);

  const int kGood = 4;
  for (int i = 1; i <= kGood; ++i) {
    peer.publish_frame(i, wall_points());
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
  }
  ASSERT_TRUE(replica_at(peer, kGood, 30)) << read_file(launcher.log_path);
  const std::unique_ptr<octomap::OcTree> before(
      peer.locked([](TopicMapReplica& r, auto&) { return new octomap::OcTree(*r.tree()); }));

  // 50,000 points > max_points 20,000 (points refused; the free rays of the frame wait unmatched).
  std::vector<Eigen::Vector3f> many;
  for (int k = 0; k < 50000; ++k) many.emplace_back(0.001f * (k % 1000) - 0.5f, 0.001f * (k / 1000) - 0.5f, 3.0f);
  peer.publish_frame(kGood + 1, many);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  // Declares 100 points (row_step 1200 B) but carries all the wall's points.
  auto lying = rt::make_message<Cloud>();
  rt::fill_cloud_xyz(*lying, wall_points(), stamp_of(kGood + 2), "camera_left_optical_frame");
  lying->width = 100;
  lying->row_step = 1200;
  peer.publish_frame(kGood + 2, lying);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  // Frame 3 again (points + rays + pose): already integrated, counting it twice would inflate the
  // wall's occupancy.
  peer.publish_frame(3, wall_points());
  // 1 + 1 + 2 (points and rays of the duplicate); the duplicate's pose is a "stale pose".
  EXPECT_TRUE(status_has(peer, "rejected 4", 20)) << status_of(peer) << "\n" << read_file(launcher.log_path);
  EXPECT_TRUE(status_has(peer, "stale poses 1", 5)) << status_of(peer);

  // 3,000,000 points = 36 MB: above the receiver's MaxSampleSize, so Cyclone drops it before
  // reassembly and the mapper never sees it.
  const double rss_before = peak_rss_mib(launcher.pid);
  {
    std::vector<Eigen::Vector3f> huge(3'000'000, Eigen::Vector3f(0.f, 0.f, 3.f));
    auto big = rt::make_message<Cloud>();
    rt::fill_cloud_xyz(*big, huge, stamp_of(kGood + 3), "camera_left_optical_frame");
    ASSERT_GT(big->data._length, 32u << 20);
    peer.publish_points(big);
  }
  const bool dropped =
      eventually([&] { return read_file(launcher.log_path).find("dropping oversize") != std::string::npos; }, 30);
  std::printf("36 MB cloud above MaxSampleSize: mapper peak RSS %.1f MiB before, %.1f MiB after\n", rss_before,
              peak_rss_mib(launcher.pid));
  ASSERT_TRUE(dropped) << "no Cyclone warning for the 36 MB sample\n" << read_file(launcher.log_path);
  EXPECT_EQ(wait_exit(launcher, 0.01), -1) << "the mapper must still be running";

  // Nothing of the bad input reached the map.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  peer.locked([&](TopicMapReplica& r, auto&) {
    EXPECT_EQ(r.sequence(), static_cast<uint64_t>(kGood));
    std::string why;
    EXPECT_TRUE(trees_identical(*r.tree(), *before, &why)) << why;
    return 0;
  });
  EXPECT_NE(status_of(peer).find("rejected 4 "), std::string::npos) << "the 36 MB sample must not be seen\n"
                                                                     << status_of(peer);

  // Out of order: frame 12 before frame 11. Both are new observations and are integrated; the
  // late one is counted.
  peer.publish_frame(12, wall_points());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  peer.publish_frame(11, wall_points());
  ASSERT_TRUE(replica_at(peer, kGood + 2, 30)) << status_of(peer) << "\n" << read_file(launcher.log_path);
  EXPECT_TRUE(status_has(peer, "late 1", 5)) << status_of(peer);
  // Frame 2 was integrated, but the window (stamp_window 4) now holds 3, 4, 11, 12: older than
  // all of them it cannot be told from a replay, so points and rays are refused.
  peer.publish_frame(2, wall_points());
  EXPECT_TRUE(status_has(peer, "rejected 6 ", 20)) << status_of(peer) << "\n" << read_file(launcher.log_path);
  EXPECT_TRUE(status_has(peer, "stale poses 2", 5)) << status_of(peer);
  const std::string log = read_file(launcher.log_path);
  for (const std::string& expect :
       {std::string("stereo/points: width*height: 50000x1 = 50000 points exceeds max_points 20000"),
        "stereo/points: data: holds " + std::to_string(12 * wall_points().size()) + " bytes, row_step * height = 1200",
        "stereo/points: header.stamp: duplicate stamp " + std::to_string(stamp_of(3)) + " ns: frame already integrated",
        "stereo/points: header.stamp: stamp " + std::to_string(stamp_of(2)) +
            " ns is older than the last 4 integrated frames (replay or clock reset?)"})
    EXPECT_NE(log.find(expect), std::string::npos) << expect << "\n" << log;
  print_stats(peer);

  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0) << read_file(launcher.log_path);
  expect_same_as_file(peer, autosave);
}

TEST(MapperComponent, MapSaveFailsCleanlyWithoutAMapper) {
  const std::string dir = test_dir("map-it");
  std::string out;
  EXPECT_EQ(run({kestrel_bin(), "map", "save", dir + "/none.ot", "--timeout", "1"}, &out, 20), 1) << out;
  EXPECT_NE(out.find("no snapshot on 'rt/map/snapshot'"), std::string::npos) << out;
  EXPECT_EQ(run({kestrel_bin(), "map", "save", dir + "/none.txt"}, &out, 20), 3) << out;
}

TEST(MapperComponent, BadParametersFailTheLaunchNamingTheKey) {
  const std::string dir = test_dir("map-it");
  const std::pair<const char*, const char*> cases[] = {
      {"T_base_camera: [1, 2, 3]", "T_base_camera: expected 9 (rotation) or 16"},
      {"T_base_camera: [1, 0, 0, 0, 1, 0, 0, 0, -1]", "T_base_camera: rotation part is not a proper rotation"},
      {"snapshot_perod_s: 1", "snapshot_perod_s: unknown parameter"},
      {"prob_hit: 0.2", "prob_hit"}};
  int n = 0;
  for (const auto& [param, expect] : cases) {
    const std::string path = dir + "/bad" + std::to_string(n++) + ".yaml";
    write_file(path, std::string("processes:\n  - name: m\n    components:\n      - type: octomap_mapper\n"
                                 "        parameters: {") + param + "}\n");
    std::string out;
    EXPECT_EQ(run({kestrel_bin(), "launch", path}, &out, 30), 3) << param << "\n" << out;
    EXPECT_NE(out.find(expect), std::string::npos) << param << "\n" << out;
  }
}

}  // namespace
}  // namespace kestrel::test
