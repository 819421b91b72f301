// `kestrel record` and `kestrel play` end to end: a demo_source in a real `kestrel launch`
// process is recorded (the recorder starts first, so the topic appears later), the file is
// checked, played into a demo_sink in another launch, and a truncated copy is played too.
// Then a real mission (sim_camera -> stereo_depth + stereo_odometry -> octomap_mapper, one
// process each) is recorded and replayed into a mapper alone, whose map must equal the live one
// leaf by leaf; @mcap/core (npm) must list the recorded file's channels and counts.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "kestrel/recorder/mcap.h"
#if KESTREL_HAVE_MISSION_COMPONENTS
#include "kestrel/octomap_mapper/fast_integrator.h"
#include "kestrel/octomap_mapper/map_io.h"
#endif
#include "kestrel/rt/cdr.h"
#include "kestrel/rt/msgs.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

constexpr int kCount = 200;

std::string source_yaml(int count) {
  return "processes:\n  - name: camera\n    components:\n      - type: demo_source\n        name: source\n"
         "        parameters: {rate_hz: 200, count: " +
         std::to_string(count) + ", wait_for_subscribers: 1, qos: log}\n";
}

std::string sink_yaml(int expect, const std::string& out_file) {
  return "processes:\n  - name: sink\n    components:\n      - type: demo_sink\n        name: sink\n"
         "        parameters: {input: demo/numbers, expect: " +
         std::to_string(expect) + ", qos: log, output_file: \"" + out_file + "\"}\n";
}

std::vector<uint64_t> numbers_in(const std::string& text) {
  std::istringstream in(text);
  std::vector<uint64_t> v;
  uint64_t x;
  while (in >> x) v.push_back(x);
  return v;
}

std::vector<uint64_t> recorded_sequence(const std::string& file) {
  mcap::McapReader reader(file);
  std::vector<uint64_t> seq;
  std::string why;
  EXPECT_TRUE(reader.read_summary(&why)) << why;
  reader.read_messages({0, UINT64_MAX, {"/demo/numbers"}}, [&](const mcap::MessageView& m) {
    EXPECT_EQ(m.schema->name, "kestrel::msg::dds_::Ping_");
    EXPECT_EQ(m.schema->encoding, "omgidl");
    EXPECT_NE(m.channel->metadata.at("offered_qos_profiles").find("durability: 1"), std::string::npos);
    seq.push_back(rt::decode<kestrel_msg_dds__Ping_>(m.data, m.size)->sequence_number);
    return true;
  });
  return seq;
}

std::vector<uint64_t> one_to(uint64_t n) {
  std::vector<uint64_t> v;
  for (uint64_t i = 1; i <= n; ++i) v.push_back(i);
  return v;
}

TEST(RecordPlay, RecordsALateTopicPlaysItBackInOrderAndPlaysTheIntactPartOfATruncatedCopy) {
  const std::string dir = test_dir("rec");
  const std::string bag = dir + "/flight.mcap";
  // 1. Record; the publisher starts after the recorder.
  Child recorder = spawn({kestrel_bin(), "record", "-o", bag, "/demo/numbers", "--chunk-size", "1024"},
                         dir + "/record.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  write_file(dir + "/source.yaml", source_yaml(kCount));
  Child source = spawn({kestrel_bin(), "launch", dir + "/source.yaml"}, dir + "/source.log");
  ASSERT_TRUE(eventually([&] { return read_file(recorder.log_path).find("recording /demo/numbers") != std::string::npos; },
                         30))
      << read_file(recorder.log_path);
  std::this_thread::sleep_for(std::chrono::seconds(3));  // 200 messages at 200 Hz
  kill(recorder.pid, SIGINT);
  EXPECT_EQ(wait_exit(recorder, 15), 0) << read_file(recorder.log_path);
  kill(source.pid, SIGINT);
  EXPECT_EQ(wait_exit(source, 15), 0) << read_file(source.log_path);

  std::string out;
  EXPECT_EQ(run({kestrel_bin(), "mcap", "check", bag}, &out), 0) << out;
  EXPECT_EQ(recorded_sequence(bag), one_to(kCount)) << read_file(recorder.log_path);

  // 2. Play into a sink in another launch; the sink stops itself after kCount messages.
  const std::string sink_out = dir + "/sink.txt";
  write_file(dir + "/sink.yaml", sink_yaml(kCount, sink_out));
  Child sink = spawn({kestrel_bin(), "launch", dir + "/sink.yaml"}, dir + "/sink.log");
  EXPECT_EQ(run({kestrel_bin(), "play", bag, "--rate", "2", "--wait", "20"}, &out, 60), 0) << out;
  EXPECT_NE(out.find("played " + std::to_string(kCount) + " messages"), std::string::npos) << out;
  EXPECT_EQ(wait_exit(sink, 20), 0) << read_file(sink.log_path);
  EXPECT_EQ(numbers_in(read_file(sink_out)), one_to(kCount));

  // 3. A copy cut in the middle of its middle chunk: play must name that chunk's offset and play
  // exactly the messages of the chunks before it.
  mcap::McapReader full_reader(bag);
  std::string why;
  ASSERT_TRUE(full_reader.read_summary(&why)) << why;
  const auto& chunks = full_reader.summary().chunk_indexes;
  ASSERT_GE(chunks.size(), 4u) << "--chunk-size 1024 should give many chunks";
  const mcap::ChunkIndex& cut_chunk = chunks[chunks.size() / 2];
  size_t intact_messages = 0;
  full_reader.read_messages({0, UINT64_MAX, {"/demo/numbers"}}, [&](const mcap::MessageView& m) {
    intact_messages += m.log_time_ns < cut_chunk.message_start_time;
    return true;
  });
  const std::string full = read_file(bag);
  const std::string cut = dir + "/cut.mcap";
  write_file(cut, full.substr(0, cut_chunk.chunk_start_offset + cut_chunk.chunk_length / 2));
  const std::string cut_out = dir + "/cut_sink.txt";
  write_file(dir + "/cut_sink.yaml", sink_yaml(0, cut_out));
  Child cut_sink = spawn({kestrel_bin(), "launch", dir + "/cut_sink.yaml"}, dir + "/cut_sink.log");
  EXPECT_EQ(run({kestrel_bin(), "play", cut, "--rate", "0", "--topics", "/demo/numbers", "--wait", "20"}, &out, 60), 1)
      << out;
  EXPECT_NE(out.find("damaged at byte " + std::to_string(cut_chunk.chunk_start_offset) + " "), std::string::npos) << out;
  std::this_thread::sleep_for(std::chrono::seconds(1));
  kill(cut_sink.pid, SIGINT);
  EXPECT_EQ(wait_exit(cut_sink, 15), 0) << read_file(cut_sink.log_path);
  const std::vector<uint64_t> prefix = numbers_in(read_file(cut_out));
  EXPECT_GT(prefix.size(), 10u) << out;
  EXPECT_EQ(prefix.size(), intact_messages) << out;
  EXPECT_EQ(prefix, one_to(prefix.size())) << "the intact chunks are played in order";
  EXPECT_NE(out.find("played " + std::to_string(prefix.size()) + " messages"), std::string::npos) << out;
}

// ---------------------------------------------------------------------------------------------
// A recorded mission, shared by the tests below (recording it takes ~20 s).

// The live pipeline without its camera: the camera is launched only once the recorder has
// subscribed to every topic the mapper reads, so the recorder and the live mapper see the same
// samples from the first frame on. A generous match timeout keeps a slow VO frame from being
// dropped live but kept in the replay (the timeout is wall time).
std::string mapper_yaml(const std::string& autosave) {
  return "      - type: octomap_mapper\n        name: octomap_mapper\n"
         "        parameters: {resolution: 0.1, max_range: 7.0, threads: 1, match_timeout_s: 10, input_qos: keep_all, "
         "autosave_period_s: 3600, autosave_path: \"" +
         autosave + "\"}\n";
}
std::string pipeline_yaml(const std::string& live_map) {
  return "processes:\n"
         "  - name: depth\n    components:\n      - type: stereo_depth\n        name: stereo_depth\n"
         "        parameters: {max_disparity: 64, max_range_m: 7, pixel_stride: 2, threads: 1, qos: state}\n"
         "  - name: vo\n    components:\n      - type: stereo_odometry\n        name: stereo_odometry\n"
         "        parameters: {qos: state, max_features: 500, initial_pose: [1.0, 1.0, 0.5, 0.1457]}\n"
         "  - name: mapper\n    components:\n" +
         mapper_yaml(live_map);
}
// 6 s of experiment1's flight at 4 Hz (25 frames); frame 0 waits for stereo_depth and VO.
std::string camera_yaml() {
  return "processes:\n  - name: camera\n    components:\n      - type: sim_camera\n        name: sim_camera\n"
         "        parameters: {world: experiment1, mode: trajectory, rate_hz: 4, width: 320, height: 240, "
         "fov_deg: 74.6, threads: 1, qos: state, wait_for_subscribers: 2, duration_s: 6, exit_at_end: true}\n";
}
const std::vector<std::string> kMapperInputs = {"/stereo/points", "/stereo/free_rays", "/odom"};

struct RecordedMission {
  std::string dir, bag, live_map, error;
};

class RecordedMissionTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
#if KESTREL_HAVE_MISSION_COMPONENTS
    mission_ = new RecordedMission(record_mission());
#endif
  }
  static void TearDownTestSuite() {
    delete mission_;
    mission_ = nullptr;
  }
  void SetUp() override {
    if (!mission_) GTEST_SKIP() << "built without sim_camera/stereo_depth/stereo_odometry/octomap_mapper";
    ASSERT_TRUE(mission_->error.empty()) << mission_->error;
  }

  static RecordedMission record_mission() {
    RecordedMission m;
    m.dir = ::testing::TempDir() + "/kestrel-rec-mission-" + std::to_string(getpid());
    std::string out;
    run({"/bin/mkdir", "-p", m.dir}, &out);
    m.bag = m.dir + "/mission.mcap";
    m.live_map = m.dir + "/live.ot";
    write_file(m.dir + "/pipeline.yaml", pipeline_yaml(m.live_map));
    write_file(m.dir + "/camera.yaml", camera_yaml());
    Child pipeline = spawn({kestrel_bin(), "launch", m.dir + "/pipeline.yaml"}, m.dir + "/pipeline.log");
    std::vector<std::string> record = {kestrel_bin(), "record", "-o", m.bag};
    record.insert(record.end(), kMapperInputs.begin(), kMapperInputs.end());
    Child recorder = spawn(record, m.dir + "/record.log");
    const bool subscribed = eventually([&] {
      const std::string log = read_file(recorder.log_path);
      for (const auto& t : kMapperInputs)
        if (log.find("recording " + t + " ") == std::string::npos) return false;
      return true;
    }, 60);
    if (!subscribed) m.error = "recorder never subscribed to every mapper input:\n" + read_file(recorder.log_path);
    Child camera;
    if (subscribed) {
      camera = spawn({kestrel_bin(), "launch", m.dir + "/camera.yaml"}, m.dir + "/camera.log");
      const int rc = wait_exit(camera, 180);
      if (rc < 0) {
        kill(camera.pid, SIGKILL);
        wait_exit(camera, 10);
      }
      if (rc != 0) m.error = "camera launch exited " + std::to_string(rc) + ":\n" + read_file(camera.log_path);
      // The mapper may still be a few frames behind (inserts take 50-200 ms on a loaded machine).
      std::this_thread::sleep_for(std::chrono::seconds(5));
    }
    kill(recorder.pid, SIGINT);
    if (wait_exit(recorder, 20) != 0) m.error += "\nrecorder did not exit 0:\n" + read_file(recorder.log_path);
    kill(pipeline.pid, SIGINT);  // the live mapper saves its map on shutdown
    if (wait_exit(pipeline, 30) != 0) m.error += "\npipeline did not exit 0:\n" + read_file(pipeline.log_path);
    if (camera.pid > 0 && m.error.empty()) std::cout << read_file(recorder.log_path);
    return m;
  }

  static std::map<std::string, uint64_t> kestrel_counts(const std::string& file) {
    mcap::McapReader reader(file);
    std::string why;
    EXPECT_TRUE(reader.read_summary(&why)) << why;
    std::map<std::string, uint64_t> counts;
    reader.read_messages({0, UINT64_MAX, {}}, [&](const mcap::MessageView& v) {
      ++counts[v.channel->topic];
      return true;
    });
    return counts;
  }

  static RecordedMission* mission_;
};
RecordedMission* RecordedMissionTest::mission_ = nullptr;

TEST_F(RecordedMissionTest, ReplayIntoAMapperAloneGivesTheLiveMapLeafByLeaf) {
#if KESTREL_HAVE_MISSION_COMPONENTS
  const RecordedMission& m = *mission_;
  std::string out;
  ASSERT_EQ(run({kestrel_bin(), "mcap", "check", m.bag}, &out), 0) << out;
  const auto counts = kestrel_counts(m.bag);
  for (const auto& t : kMapperInputs) EXPECT_GE(counts.count(t) ? counts.at(t) : 0, 20u) << t;

  // The same mapper, alone, fed only by `kestrel play` at the recorded pace (its inputs are
  // best-effort keep-last 5: a pace it kept up with live cannot overrun it).
  const std::string replay_map = m.dir + "/replay.ot";
  write_file(m.dir + "/replay.yaml", "processes:\n  - name: mapper\n    components:\n" + mapper_yaml(replay_map));
  Child mapper = spawn({kestrel_bin(), "launch", m.dir + "/replay.yaml"}, m.dir + "/replay.log");
  EXPECT_EQ(run({kestrel_bin(), "play", m.bag, "--rate", "1", "--wait", "30"}, &out, 120), 0) << out;
  std::this_thread::sleep_for(std::chrono::seconds(3));
  kill(mapper.pid, SIGINT);
  ASSERT_EQ(wait_exit(mapper, 30), 0) << read_file(mapper.log_path);

  const auto live = octomap_mapper::load_map(m.live_map);
  const auto replayed = octomap_mapper::load_map(replay_map);
  // A real map, not two empty trees: 25 frames of a 7 m range see ground, trees and the pole.
  EXPECT_GT(live->getNumLeafNodes(), 5000u);
  std::string why;
  EXPECT_TRUE(octomap_mapper::trees_identical(*live, *replayed, &why)) << why << "\nlive mapper:\n"
                                                         << read_file(m.dir + "/pipeline.log") << "\nreplay mapper:\n"
                                                         << read_file(mapper.log_path);
  std::cout << "live map " << live->getNumLeafNodes() << " leaves, replayed map " << replayed->getNumLeafNodes()
            << " leaves\n";
#endif
}

TEST_F(RecordedMissionTest, McapCoreListsTheRecordedChannelsAndCounts) {
  const char* src = std::getenv("KESTREL_SOURCE_DIR");
  const std::string node_dir = std::string(src ? src : ".") + "/components/recorder/test/node";
  std::string out;
  if (run({"/bin/sh", "-c", "command -v node"}, &out) != 0) GTEST_SKIP() << "node not installed";
  if (run({"/bin/test", "-d", node_dir + "/node_modules/@mcap/core"}, &out) != 0)
    GTEST_SKIP() << "@mcap/core not installed (cd " << node_dir << " && npm ci)";
  // stdout only: node's own warnings on stderr must not corrupt the JSON.
  const std::string listing = mission_->dir + "/mcap_core.json";
  ASSERT_EQ(run({"/bin/sh", "-c", "node \"$0\" \"$1\" > \"$2\"", node_dir + "/list_mcap.mjs", mission_->bag, listing},
                &out, 60),
            0)
      << out;
  out = read_file(listing);
  const nlohmann::json listed = nlohmann::json::parse(out, nullptr, false);
  ASSERT_FALSE(listed.is_discarded()) << out;
  EXPECT_EQ(listed["profile"], "ros2");
  EXPECT_EQ(listed["data_crc"], "ok");
  EXPECT_EQ(listed["log_time_ordered"], true);
  const auto counts = kestrel_counts(mission_->bag);
  std::map<std::string, uint64_t> theirs;
  for (const auto& ch : listed["channels"]) {
    theirs[ch["topic"].get<std::string>()] = ch["messages"].get<uint64_t>();
    EXPECT_EQ(ch["message_encoding"], "cdr");
    EXPECT_EQ(ch["schema_encoding"], "omgidl");
  }
  EXPECT_EQ(theirs, counts) << out;
  uint64_t total = 0;
  for (const auto& [topic, n] : counts) total += n;
  EXPECT_EQ(listed["messages"].get<uint64_t>(), total);
  EXPECT_EQ(listed["streamed_messages"].get<uint64_t>(), total);
}

}  // namespace
}  // namespace kestrel::test
