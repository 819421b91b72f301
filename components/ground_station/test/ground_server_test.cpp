// GroundServer over real sockets: a websocketpp client and raw HTTP requests.
#define ASIO_STANDALONE
#include <gtest/gtest.h>
#include <unistd.h>

#include <websocketpp/client.hpp>
#include <websocketpp/config/asio_no_tls_client.hpp>

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <thread>

#include "kestrel/common/error.h"
#include "kestrel/ground_station/ground_server.h"
#include "kestrel/ground_station/voxel_frame.h"
#include "ws_test_client.h"

namespace fs = std::filesystem;
using namespace kestrel::ground;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

class WebRoot {
 public:
  WebRoot() {
    dir_ = fs::temp_directory_path() / ("kestrel_ground_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_ / "dist");
    std::ofstream(dir_ / "index.html") << "<!doctype html><title>kestrel</title>";
    std::ofstream(dir_ / "dist" / "app.js") << "console.log('app');";
    std::ofstream(dir_.parent_path() / "kestrel_ground_secret.txt") << "secret";
  }
  ~WebRoot() { fs::remove_all(dir_); }
  std::string path() const { return dir_.string(); }

 private:
  fs::path dir_;
};

using kestrel::ground::test_util::TestClient;
using kestrel::ground::test_util::http_get;

Options test_options(const WebRoot& root) {
  Options o;
  o.port = 0;
  o.bind_address = "127.0.0.1";
  o.web_root = root.path();
  return o;
}

std::vector<std::array<float, 3>> grid_voxels(int n, float size) {
  std::vector<std::array<float, 3>> v;
  for (int i = 0; i < n; ++i) v.push_back({(i % 10 + 0.5f) * size, (i / 10 + 0.5f) * size, 0.5f * size});
  return v;
}

}  // namespace

TEST(GroundServer, ServesStaticFilesAndRejectsPathsOutsideTheWebRoot) {
  WebRoot root;
  GroundServer server(test_options(root));
  server.start();
  ASSERT_GT(server.port(), 0);
  auto [status, body] = http_get(server.port(), "/");
  EXPECT_EQ(status, 200);
  EXPECT_NE(body.find("<title>kestrel</title>"), std::string::npos);
  EXPECT_EQ(http_get(server.port(), "/dist/app.js?v=1").second, "console.log('app');");
  EXPECT_EQ(http_get(server.port(), "/missing.js").first, 404);
  EXPECT_EQ(http_get(server.port(), "/../kestrel_ground_secret.txt").first, 404);
  EXPECT_EQ(http_get(server.port(), "/%2e%2e/kestrel_ground_secret.txt").first, 404);
  auto [s2, goals] = http_get(server.port(), "/api/goals");
  EXPECT_EQ(s2, 200);
  EXPECT_EQ(json::parse(goals), json::array());
  server.stop();
  EXPECT_FALSE(server.running());
}

TEST(GroundServer, RefusesAMissingWebRootAndABusyPort) {
  Options o;
  o.port = 0;
  o.web_root = "/nonexistent/kestrel/web";
  GroundServer bad(o);
  EXPECT_THROW(bad.start(), kestrel::InputError);
  WebRoot root;
  GroundServer first(test_options(root));
  first.start();
  Options same = test_options(root);
  same.port = first.port();
  GroundServer second(same);
  EXPECT_THROW(second.start(), std::runtime_error);
}

TEST(GroundServer, LateBrowserGetsAFullSnapshotThenOnlyDeltas) {
  WebRoot root;
  GroundServer server(test_options(root));
  server.start();
  const float s = 0.2f;
  auto voxels = grid_voxels(50, s);
  server.publish_voxels(voxels, s);
  Pose pose;
  pose.t = 1.0;
  pose.position = {1, 2, 3};
  server.publish_pose(pose);
  server.publish_path({{0, 0, 1}, {1, 0, 1}, {2, 1, 1}}, {{0, 0, 1}, {2, 1, 1}});
  server.publish_goal({2, 1, 1});
  server.publish_stats(json::array({{{"name", "vo"}, {"rate_hz", 20}}}));

  TestClient client(server.port());
  auto hello = client.wait_json("hello");
  ASSERT_TRUE(hello);
  auto full = client.wait_voxels();
  ASSERT_TRUE(full);
  EXPECT_EQ(full->kind, VoxelFrame::kFull);
  EXPECT_FLOAT_EQ(full->voxel_size, s);
  EXPECT_EQ(full->added.size(), 50u);
  auto traj = client.wait_json("trajectory");
  ASSERT_TRUE(traj);
  EXPECT_EQ((*traj)["points"].size(), 1u);
  auto p = client.wait_json("pose");
  ASSERT_TRUE(p);
  EXPECT_EQ((*p)["p"], json({1, 2, 3}));
  auto path = client.wait_json("path");
  ASSERT_TRUE(path);
  EXPECT_EQ((*path)["raw"].size(), 3u);
  EXPECT_EQ((*path)["smoothed"].size(), 2u);
  ASSERT_TRUE(client.wait_json("goal"));
  ASSERT_TRUE(client.wait_json("stats"));

  // Now change the map: drop the first 10, add 5 new ones.
  auto next = std::vector<std::array<float, 3>>(voxels.begin() + 10, voxels.end());
  for (int i = 0; i < 5; ++i) next.push_back({(i + 0.5f) * s, 20 * s, 3.5f * s});
  server.publish_voxels(next, s);
  auto delta = client.wait_voxels();
  ASSERT_TRUE(delta);
  EXPECT_EQ(delta->kind, VoxelFrame::kDelta);
  EXPECT_EQ(delta->added.size(), 5u);
  EXPECT_EQ(delta->removed.size(), 10u);
  EXPECT_EQ(server.state().voxels, 45u);
  // The same set again sends nothing; a pose does.
  server.publish_voxels(next, s);
  pose.t = 2.0;
  pose.position = {1.5, 2, 3};
  server.publish_pose(pose);
  auto p2 = client.wait_json("pose");
  ASSERT_TRUE(p2);
  EXPECT_TRUE((*p2)["append"].get<bool>());
  EXPECT_FALSE(client.wait_voxels(200ms));
  EXPECT_EQ(server.state().trajectory_points, 2u);
}

TEST(GroundServer, GoalsFromTheBrowserReachTheCallbackAndBadOnesAreRejected) {
  WebRoot root;
  GroundServer server(test_options(root));
  std::mutex m;
  std::vector<Vec3> got;
  server.set_goal_callback([&](double x, double y, double z) {
    std::lock_guard<std::mutex> lock(m);
    got.push_back({x, y, z});
  });
  server.start();
  TestClient client(server.port());
  client.send(R"({"type":"set_goal","x":4.5,"y":-2,"z":1.25})");
  auto echo = client.wait_json("goal");
  ASSERT_TRUE(echo);
  EXPECT_EQ((*echo)["p"], json({4.5, -2, 1.25}));
  EXPECT_EQ((*echo)["source"], "ui");
  client.send(R"({"type":"set_goal","x":1,"y":2})");
  auto err = client.wait_json("error");
  ASSERT_TRUE(err);
  EXPECT_NE((*err)["message"].get<std::string>().find("z"), std::string::npos);
  client.send(R"({"type":"set_goal","x":1e9,"y":2,"z":1})");
  ASSERT_TRUE(client.wait_json("error"));
  client.send("not json at all");
  ASSERT_TRUE(client.wait_json("error"));
  {
    std::lock_guard<std::mutex> lock(m);
    ASSERT_EQ(got.size(), 1u);
    EXPECT_DOUBLE_EQ(got[0].x, 4.5);
    EXPECT_DOUBLE_EQ(got[0].y, -2);
    EXPECT_DOUBLE_EQ(got[0].z, 1.25);
  }
  const json goals = json::parse(http_get(server.port(), "/api/goals").second);
  ASSERT_EQ(goals.size(), 1u);
  EXPECT_DOUBLE_EQ(goals[0]["x"].get<double>(), 4.5);
}

TEST(GroundServer, SourceRestartResetsStateAndBrowsers) {
  WebRoot root;
  GroundServer server(test_options(root));
  server.start();
  server.publish_voxels(grid_voxels(20, 0.1f), 0.1);
  Pose pose;
  pose.t = 50;
  server.publish_pose(pose);
  TestClient client(server.port());
  ASSERT_TRUE(client.wait_json("pose"));
  pose.t = 0.5;  // time went backwards: the source restarted
  server.publish_pose(pose);
  auto reset = client.wait_json("reset");
  ASSERT_TRUE(reset);
  EXPECT_EQ((*reset)["generation"], 1);
  const ServerState st = server.state();
  EXPECT_EQ(st.voxels, 0u);
  EXPECT_EQ(st.trajectory_points, 1u);  // the new run's first pose
  EXPECT_EQ(st.generation, 1u);
  server.publish_voxels(grid_voxels(3, 0.1f), 0.1);
  auto v = client.wait_voxels();
  ASSERT_TRUE(v);
  EXPECT_EQ(v->generation, 1u);
  EXPECT_EQ(v->added.size(), 3u);
}

TEST(GroundServer, SurvivesBrowsersVanishingAndStopsCleanlyWithBrowsersConnected) {
  WebRoot root;
  GroundServer server(test_options(root));
  server.start();
  {
    TestClient a(server.port());
    TestClient b(server.port());
    ASSERT_TRUE(a.wait_json("hello"));
    ASSERT_TRUE(b.wait_json("hello"));
    EXPECT_EQ(server.state().clients, 2u);
    a.drop();  // killed tab: no close handshake
    for (int i = 0; i < 50; ++i) server.publish_voxels(grid_voxels(i + 1, 0.1f), 0.1);
    EXPECT_TRUE(b.wait_voxels());
  }
  for (int i = 0; i < 100 && server.state().clients != 0; ++i) std::this_thread::sleep_for(20ms);
  EXPECT_EQ(server.state().clients, 0u);
  TestClient c(server.port());
  auto full = c.wait_voxels();
  ASSERT_TRUE(full);
  EXPECT_EQ(full->added.size(), 50u);
  const auto t0 = std::chrono::steady_clock::now();
  server.stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2900ms);  // graceful path, not the forced one
  int code = 0;
  ASSERT_TRUE(c.wait_closed(3s, &code));
  EXPECT_EQ(code, websocketpp::close::status::going_away);
  server.stop();  // idempotent
}

TEST(VoxelFrame, RoundTripsAndRejectsMalformedFrames) {
  const std::vector<std::array<float, 3>> a = {{0.05f, 0.15f, -0.05f}, {1, 2, 3}}, r = {{4, 5, 6}};
  const std::string bytes = encode_voxel_frame(VoxelFrame::kDelta, 0.1f, 7, a, r);
  EXPECT_EQ(bytes.size(), kVoxelFrameHeaderBytes + 12 * 3);
  const auto f = decode_voxel_frame(bytes);
  EXPECT_EQ(f.kind, VoxelFrame::kDelta);
  EXPECT_EQ(f.generation, 7u);
  EXPECT_EQ(f.added, a);
  EXPECT_EQ(f.removed, r);
  EXPECT_THROW(decode_voxel_frame(bytes.substr(0, bytes.size() - 1)), std::invalid_argument);
  EXPECT_THROW(decode_voxel_frame("abc"), std::invalid_argument);
  // Keys: centres on integer and half-integer multiples stay distinct and stable.
  EXPECT_NE(voxel_key({0.05f, 0, 0}, 0.1), voxel_key({0.1f, 0, 0}, 0.1));
  EXPECT_EQ(voxel_key({0.05f, 0, 0}, 0.1), voxel_key({0.0500001f, 0, 0}, 0.1));
  VoxelSet set;
  std::vector<std::array<float, 3>> added, removed;
  apply_voxel_delta(set, 0.1, a, {}, &added, &removed);
  EXPECT_EQ(added.size(), 2u);
  added.clear();
  apply_voxel_delta(set, 0.1, a, {{1, 2, 3}}, &added, &removed);
  EXPECT_EQ(added.size(), 1u);  // {1,2,3} removed then re-added; the other was already there
  EXPECT_EQ(removed.size(), 1u);
}

namespace {
/// A browser that stops reading: raw socket, WebSocket handshake, then frames parsed by hand.
class StalledBrowser {
 public:
  explicit StalledBrowser(uint16_t port) : socket_(io_) {
    socket_.connect({asio::ip::make_address("127.0.0.1"), port});
    const std::string req =
        "GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";
    asio::write(socket_, asio::buffer(req));
    asio::read_until(socket_, asio::dynamic_buffer(buffer_), "\r\n\r\n");
    buffer_.erase(0, buffer_.find("\r\n\r\n") + 4);
  }
  /// Reads for `ms` and returns every complete frame (opcode, payload).
  std::vector<std::pair<int, std::string>> drain(int ms) {
    std::vector<std::pair<int, std::string>> frames;
    socket_.non_blocking(true);
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
    std::array<char, 65536> chunk;
    while (std::chrono::steady_clock::now() < until) {
      asio::error_code ec;
      const size_t n = socket_.read_some(asio::buffer(chunk), ec);
      if (n > 0)
        buffer_.append(chunk.data(), n);
      else
        std::this_thread::sleep_for(5ms);
      for (;;) {  // unmasked server frames, FIN set (websocketpp does not fragment)
        if (buffer_.size() < 2) break;
        const auto b = [&](size_t i) { return static_cast<uint8_t>(buffer_[i]); };
        uint64_t len = b(1) & 0x7F;
        size_t head = 2;
        if (len == 126) {
          if (buffer_.size() < 4) break;
          len = (uint64_t{b(2)} << 8) | b(3);
          head = 4;
        } else if (len == 127) {
          if (buffer_.size() < 10) break;
          len = 0;
          for (int i = 0; i < 8; ++i) len = (len << 8) | b(2 + i);
          head = 10;
        }
        if (buffer_.size() < head + len) break;
        frames.emplace_back(b(0) & 0x0F, buffer_.substr(head, len));
        buffer_.erase(0, head + len);
      }
    }
    return frames;
  }

 private:
  asio::io_context io_;
  asio::ip::tcp::socket socket_;
  std::string buffer_;
};
}  // namespace

TEST(GroundServer, StalledBrowserIsResynchronisedInsteadOfQueueingForever) {
  WebRoot root;
  Options o = test_options(root);
  o.max_buffered_bytes = 64 * 1024;
  GroundServer server(o);
  server.start();
  StalledBrowser browser(server.port());
  std::this_thread::sleep_for(100ms);
  // 40 map updates of ~20k voxels (~240 KB each) while the browser reads nothing.
  std::vector<std::array<float, 3>> set;
  for (int round = 0; round < 40; ++round) {
    set.clear();
    for (int i = 0; i < 20000; ++i) set.push_back({0.1f * (i % 200) + 0.05f, 0.1f * (i / 200) + 0.05f, 0.1f * round});
    server.publish_voxels(set, 0.1);
  }
  std::this_thread::sleep_for(300ms);
  // Now it reads again: replaying what arrived must end in exactly the server's final set.
  // One more (tiny) change lets the server notice the drained connection and resync it.
  std::vector<std::pair<int, std::string>> frames = browser.drain(1500);
  set.push_back({50.05f, 50.05f, 0.05f});
  server.publish_voxels(set, 0.1);
  auto more = browser.drain(1500);
  frames.insert(frames.end(), more.begin(), more.end());
  size_t voxel_frames = 0, full_frames = 0;
  VoxelSet replay;
  for (const auto& [opcode, payload] : frames) {
    if (opcode != 2) continue;
    const auto f = decode_voxel_frame(payload);
    ++voxel_frames;
    if (f.kind == VoxelFrame::kFull) {
      ++full_frames;
      replay.clear();
    }
    std::vector<std::array<float, 3>> a, r;
    apply_voxel_delta(replay, f.voxel_size, f.added, f.removed, &a, &r);
  }
  std::string kinds;
  for (const auto& [opcode, payload] : frames) kinds += std::to_string(opcode) + (opcode == 2 ? (decode_voxel_frame(payload).kind == VoxelFrame::kFull ? "F" : "D") : "") + " ";
  EXPECT_LT(voxel_frames, 41u) << "a stalled browser must not get every delta queued";
  SCOPED_TRACE("frames: " + kinds);
  EXPECT_GE(full_frames, 2u) << "initial snapshot + at least one resync";
  EXPECT_EQ(replay.size(), set.size());
  const VoxelSet expected = make_voxel_set(set, 0.1);
  for (const auto& [k, c] : expected) EXPECT_TRUE(replay.count(k)) << c[0] << "," << c[1] << "," << c[2];
  server.stop();
}
