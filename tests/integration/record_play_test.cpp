// `kestrel record` and `kestrel play` end to end: a demo_source in a real `kestrel launch`
// process is recorded (the recorder starts first, so the topic appears later), the file is
// checked, played into a demo_sink in another launch, and a truncated copy is played too.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <sstream>
#include <thread>

#include "kestrel/recorder/mcap.h"
#include "kestrel/rt/cdr.h"
#include "kestrel/rt/msgs.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

constexpr int kCount = 200;

std::string tmpdir() {
  std::string d = ::testing::TempDir() + "/kestrel-rec-" + std::to_string(getpid()) + "-" +
                  ::testing::UnitTest::GetInstance()->current_test_info()->name();
  std::string out;
  run({"/bin/mkdir", "-p", d}, &out);
  return d;
}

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
  const std::string dir = tmpdir();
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

  // 3. A copy cut in the middle: the damage offset is reported, the intact prefix is played.
  const std::string full = read_file(bag);
  const std::string cut = dir + "/cut.mcap";
  write_file(cut, full.substr(0, full.size() / 2));
  const std::string cut_out = dir + "/cut_sink.txt";
  write_file(dir + "/cut_sink.yaml", sink_yaml(0, cut_out));
  Child cut_sink = spawn({kestrel_bin(), "launch", dir + "/cut_sink.yaml"}, dir + "/cut_sink.log");
  EXPECT_EQ(run({kestrel_bin(), "play", cut, "--rate", "0", "--topics", "/demo/numbers", "--wait", "20"}, &out, 60), 1)
      << out;
  EXPECT_NE(out.find("damaged at byte"), std::string::npos) << out;
  std::this_thread::sleep_for(std::chrono::seconds(1));
  kill(cut_sink.pid, SIGINT);
  EXPECT_EQ(wait_exit(cut_sink, 15), 0) << read_file(cut_sink.log_path);
  const std::vector<uint64_t> prefix = numbers_in(read_file(cut_out));
  EXPECT_GT(prefix.size(), 10u) << out;
  EXPECT_LT(prefix.size(), static_cast<size_t>(kCount)) << out;
  EXPECT_EQ(prefix, one_to(prefix.size())) << "the intact chunks are played in order";
  EXPECT_NE(out.find("played " + std::to_string(prefix.size()) + " messages"), std::string::npos) << out;
}

}  // namespace
}  // namespace kestrel::test
