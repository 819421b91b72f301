// kestrel_mcap: CRC, round trips, indexed reads, the real rosbag2 file, damaged files.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include "kestrel/common/error.h"
#include "kestrel/recorder/mcap.h"

namespace fs = std::filesystem;
using namespace kestrel::mcap;

namespace {

const char* kNav2 = "../shared/data/mcap/nav2_turtlebot.mcap";

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() / ("kestrel_mcap_test_" + std::to_string(::getpid()) + "_" +
                                         std::to_string(counter_++));
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
  static inline int counter_ = 0;
};

struct Written {
  uint16_t channel;
  uint64_t log_time;
  std::vector<uint8_t> bytes;
};

/// Writes `n` messages round-robin on 3 channels with random payloads; returns what was written.
std::vector<Written> write_sample(const std::string& path, WriterOptions opt, int n, bool shuffle_times = false) {
  McapWriter w(path, opt);
  const uint16_t s1 = w.add_schema("sensor_msgs::msg::dds_::Image_", "omgidl",
                                   std::string("module sensor_msgs { module msg { struct Image { long w; }; }; };"));
  const uint16_t s2 = w.add_schema("geometry_msgs/msg/PoseStamped", "ros2msg", std::string("float64 x\n"));
  std::vector<uint16_t> ch = {
      w.add_channel(s1, "/cam/left", "cdr", {{"offered_qos_profiles", "- depth: 1\n"}}),
      w.add_channel(s2, "/pose", "cdr"),
      w.add_channel(0, "/raw", "cdr"),
  };
  std::mt19937 rng(7);
  std::vector<Written> out;
  for (int i = 0; i < n; ++i) {
    Written m;
    m.channel = ch[i % 3];
    m.log_time = 1000 + static_cast<uint64_t>(i) * 10;
    if (shuffle_times) m.log_time = 1000 + (rng() % 100000);
    m.bytes.resize(rng() % 900);
    for (auto& b : m.bytes) b = static_cast<uint8_t>(rng());
    w.write(m.channel, m.log_time, m.log_time + 1, m.bytes);
    out.push_back(std::move(m));
  }
  w.close();
  return out;
}

std::vector<uint8_t> slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}
void spit(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

/// A 300-message file in 4 KiB chunks plus what its intact index says, for damage tests.
struct ChunkedSample {
  explicit ChunkedSample(Compression compression) {
    WriterOptions opt;
    opt.chunk_size = 4096;
    opt.compression = compression;
    write_sample(dir.file("full.mcap"), opt, 300);
    McapReader full(dir.file("full.mcap"));
    EXPECT_TRUE(full.read_summary());
    chunks = full.summary().chunk_indexes;
    full.read_messages({}, [&](const MessageView& m) { return ++per_chunk[m.chunk_offset], true; });
    bytes = slurp(dir.file("full.mcap"));
  }
  /// Messages stored in the chunks before chunk k.
  uint64_t messages_before(size_t k) const {
    uint64_t n = 0;
    for (size_t c = 0; c < k; ++c) n += per_chunk.at(chunks[c].chunk_start_offset);
    return n;
  }
  TempDir dir;
  std::vector<ChunkIndex> chunks;
  std::map<uint64_t, uint64_t> per_chunk;  // chunk offset -> messages
  std::vector<uint8_t> bytes;
};

}  // namespace

TEST(Crc32, MatchesTheStandardCheckValue) {
  const char* text = "123456789";
  EXPECT_EQ(crc32(text, 9), 0xCBF43926u);
  EXPECT_EQ(crc32_bytewise(0, text, 9), 0xCBF43926u);
  EXPECT_EQ(crc32(text, 0), 0u);
}

TEST(Crc32, SlicingEqualsBytewiseAndIsIncremental) {
  std::mt19937 rng(1);
  std::vector<uint8_t> data(10007);
  for (auto& b : data) b = static_cast<uint8_t>(rng());
  for (size_t n : {1u, 7u, 8u, 9u, 63u, 1000u, 10007u}) {
    EXPECT_EQ(crc32(data.data(), n), crc32_bytewise(0, data.data(), n)) << n;
    const size_t half = n / 3;
    EXPECT_EQ(crc32_update(crc32(data.data(), half), data.data() + half, n - half), crc32(data.data(), n)) << n;
  }
}

TEST(McapRoundTrip, ZstdChunkedIndexedFileReadsBackExactly) {
  TempDir dir;
  WriterOptions opt;
  opt.chunk_size = 4096;
  const auto written = write_sample(dir.file("a.mcap"), opt, 300);
  McapReader r(dir.file("a.mcap"));
  ASSERT_TRUE(r.read_summary());
  const auto& s = r.summary();
  ASSERT_TRUE(s.statistics);
  EXPECT_EQ(s.statistics->message_count, 300u);
  EXPECT_EQ(s.schemas.size(), 2u);
  EXPECT_EQ(s.channels.size(), 3u);
  EXPECT_GT(s.chunk_indexes.size(), 10u);
  EXPECT_EQ(s.chunk_indexes.size(), s.statistics->chunk_count);
  EXPECT_EQ(s.channels.at(0).metadata.at("offered_qos_profiles"), "- depth: 1\n");
  EXPECT_EQ(s.chunk_indexes[0].compression, "zstd");
  EXPECT_EQ(s.statistics->message_start_time, 1000u);
  EXPECT_EQ(s.statistics->message_end_time, 1000u + 299 * 10);

  size_t i = 0;
  r.read_messages({}, [&](const MessageView& m) {
    EXPECT_EQ(m.channel->id, written[i].channel);
    EXPECT_EQ(m.log_time_ns, written[i].log_time);
    EXPECT_EQ(m.publish_time_ns, written[i].log_time + 1);
    EXPECT_EQ(std::vector<uint8_t>(m.data, m.data + m.size), written[i].bytes);
    if (m.channel->topic == "/raw") {
      EXPECT_EQ(m.schema, nullptr);
    } else {
      EXPECT_NE(m.schema, nullptr);
    }
    ++i;
    return true;
  });
  EXPECT_EQ(i, written.size());

  const ScanReport rep = r.scan();
  EXPECT_TRUE(rep.ok()) << (rep.damage.empty() ? "" : rep.damage[0].what);
  EXPECT_EQ(rep.messages, 300u);
  EXPECT_TRUE(rep.data_crc_checked && rep.data_crc_ok);
  EXPECT_TRUE(rep.summary_crc_checked && rep.summary_crc_ok);
  EXPECT_EQ(rep.chunk_crcs_checked, s.chunk_indexes.size());
  EXPECT_EQ(rep.compressions, std::set<std::string>{"zstd"});
}

TEST(McapRoundTrip, UncompressedAndUnchunkedFilesReadBack) {
  TempDir dir;
  WriterOptions plain;
  plain.compression = Compression::kNone;
  plain.chunk_size = 2000;
  write_sample(dir.file("plain.mcap"), plain, 90);
  WriterOptions unchunked;
  unchunked.chunk_size = 0;
  unchunked.profile = "ros2";
  write_sample(dir.file("flat.mcap"), unchunked, 90);
  for (const char* name : {"plain.mcap", "flat.mcap"}) {
    McapReader r(dir.file(name));
    ASSERT_TRUE(r.read_summary()) << name;
    uint64_t n = 0;
    r.read_messages({}, [&](const MessageView&) { return ++n, true; });
    EXPECT_EQ(n, 90u) << name;
    const ScanReport rep = r.scan();
    EXPECT_TRUE(rep.ok()) << name;
    EXPECT_EQ(rep.messages, 90u) << name;
  }
  EXPECT_EQ(McapReader(dir.file("flat.mcap")).scan().profile, "ros2");
  EXPECT_EQ(McapReader(dir.file("plain.mcap")).scan().compressions, std::set<std::string>{""});
}

TEST(McapRead, TimeRangeAndTopicFilterAndLogTimeOrder) {
  TempDir dir;
  WriterOptions opt;
  opt.chunk_size = 3000;
  const auto written = write_sample(dir.file("s.mcap"), opt, 400, /*shuffle_times=*/true);
  McapReader r(dir.file("s.mcap"));
  ASSERT_TRUE(r.read_summary());
  ReadFilter f;
  f.start_ns = 20000;
  f.end_ns = 60000;
  f.topics = {"/pose"};
  uint64_t expected = 0;
  for (const auto& w : written)
    if (w.channel == 1 && w.log_time >= f.start_ns && w.log_time < f.end_ns) ++expected;
  uint64_t n = 0, last = 0;
  r.read_messages(f, [&](const MessageView& m) {
    EXPECT_EQ(m.channel->topic, "/pose");
    EXPECT_GE(m.log_time_ns, f.start_ns);
    EXPECT_LT(m.log_time_ns, f.end_ns);
    EXPECT_GE(m.log_time_ns, last);  // merged across overlapping chunks
    last = m.log_time_ns;
    return ++n, true;
  });
  EXPECT_EQ(n, expected);
  EXPECT_GT(n, 10u);
  // Early stop.
  n = 0;
  r.read_messages({}, [&](const MessageView&) { return ++n < 5; });
  EXPECT_EQ(n, 5u);
}

TEST(McapWriter, RejectsMisuse) {
  TempDir dir;
  McapWriter w(dir.file("x.mcap"));
  EXPECT_THROW(w.write(3, 0, 0, nullptr, 0), std::invalid_argument);
  EXPECT_THROW(w.add_channel(9, "/t", "cdr"), std::invalid_argument);
  const uint16_t s = w.add_schema("a", "omgidl", std::string("x"));
  EXPECT_EQ(w.add_schema("a", "omgidl", std::string("x")), s);  // deduplicated
  w.close();
  EXPECT_THROW(w.add_channel(s, "/t", "cdr"), std::invalid_argument);
  EXPECT_THROW(McapWriter("/nonexistent_dir_kestrel/x.mcap"), std::runtime_error);
}

TEST(McapReader, RejectsNonMcapInput) {
  TempDir dir;
  spit(dir.file("empty.mcap"), {});
  spit(dir.file("text.mcap"), {'h', 'e', 'l', 'l', 'o', ' ', 'w', 'o', 'r', 'l', 'd'});
  EXPECT_THROW(McapReader(dir.file("empty.mcap")), kestrel::InputError);
  try {
    McapReader r(dir.file("text.mcap"));
    FAIL() << "expected InputError";
  } catch (const kestrel::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("text.mcap"), std::string::npos);
    EXPECT_EQ(e.field(), "magic");
  }
  EXPECT_THROW(McapReader(dir.file("missing.mcap")), kestrel::InputError);
}

TEST(McapDamage, TruncatedFileKeepsEveryMessageBeforeTheCut) {
  ChunkedSample sample(Compression::kZstd);
  const auto& chunks = sample.chunks;
  const auto& bytes = sample.bytes;
  TempDir& dir = sample.dir;
  ASSERT_GT(chunks.size(), 6u);
  // Cut in the middle of chunk k: chunks 0..k-1 stay intact.
  for (size_t k : {size_t{0}, size_t{3}, chunks.size() - 1}) {
    const uint64_t cut = chunks[k].chunk_start_offset + chunks[k].chunk_length / 2;
    std::vector<uint8_t> part(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(cut));
    const std::string path = dir.file("cut" + std::to_string(k) + ".mcap");
    spit(path, part);
    McapReader r(path);
    EXPECT_FALSE(r.read_summary());
    const uint64_t expected = sample.messages_before(k);
    uint64_t got = 0;
    const ScanReport rep = r.scan([&](const MessageView&) { return ++got, true; });
    EXPECT_TRUE(rep.truncated);
    ASSERT_FALSE(rep.damage.empty());
    EXPECT_EQ(rep.damage.front().offset, chunks[k].chunk_start_offset) << rep.damage.front().what;
    EXPECT_EQ(rep.messages, expected);
    EXPECT_EQ(got, expected);
    EXPECT_EQ(rep.chunks_ok, k);
    EXPECT_FALSE(rep.ok());
  }
  // Cut inside a record header and just before the footer.
  for (uint64_t cut : {uint64_t{12}, static_cast<uint64_t>(bytes.size() - 10)}) {
    std::vector<uint8_t> part(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(cut));
    spit(dir.file("c.mcap"), part);
    McapReader r(dir.file("c.mcap"));
    const ScanReport rep = r.scan();
    EXPECT_TRUE(rep.truncated) << cut;
    ASSERT_FALSE(rep.damage.empty());
    EXPECT_LE(rep.damage.front().offset, cut);
  }
}

TEST(McapDamage, CorruptChunkIsReportedAndLaterChunksAreKept) {
  // Uncompressed: a flipped byte then passes decompression and only the chunk CRC catches it.
  ChunkedSample sample(Compression::kNone);
  const auto& chunks = sample.chunks;
  auto bytes = sample.bytes;
  TempDir& dir = sample.dir;
  const auto& per_chunk = sample.per_chunk;
  ASSERT_GT(chunks.size(), 5u);
  const ChunkIndex& bad = chunks[2];
  bytes[bad.chunk_start_offset + bad.chunk_length - 100] ^= 0x5A;
  spit(dir.file("bad.mcap"), bytes);
  McapReader r(dir.file("bad.mcap"));
  const ScanReport rep = r.scan();
  ASSERT_FALSE(rep.damage.empty());
  const Damage* chunk_damage = nullptr;
  for (const auto& d : rep.damage)
    if (d.what.find("CRC mismatch") != std::string::npos && d.offset == bad.chunk_start_offset) chunk_damage = &d;
  ASSERT_NE(chunk_damage, nullptr) << rep.damage.front().what;
  EXPECT_EQ(chunk_damage->resume, bad.chunk_start_offset + bad.chunk_length);
  EXPECT_EQ(rep.chunks_bad, 1u);
  EXPECT_EQ(rep.chunks_ok, chunks.size() - 1);
  EXPECT_EQ(rep.messages, 300u - per_chunk.at(bad.chunk_start_offset));
  EXPECT_TRUE(rep.data_crc_checked);
  EXPECT_FALSE(rep.data_crc_ok);
  // The indexed path refuses the corrupt chunk with an error naming the file and chunk.
  ASSERT_TRUE(r.read_summary());
  try {
    r.read_messages({}, [](const MessageView&) { return true; });
    FAIL() << "expected InputError";
  } catch (const kestrel::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.mcap"), std::string::npos);
    EXPECT_NE(e.field().find(std::to_string(bad.chunk_start_offset)), std::string::npos);
  }
}

TEST(McapDamage, ScanResynchronisesAfterAGarbledRecordLength) {
  ChunkedSample sample(Compression::kZstd);
  const auto& chunks = sample.chunks;
  auto bytes = sample.bytes;
  TempDir& dir = sample.dir;
  ASSERT_GT(chunks.size(), 3u);
  // Overwrite the length field of chunk 1 with garbage: the record chain is broken there.
  const uint64_t at = chunks[1].chunk_start_offset;
  for (int i = 1; i <= 8; ++i) bytes[at + i] = 0xEE;
  spit(dir.file("garbled.mcap"), bytes);
  McapReader r(dir.file("garbled.mcap"));
  const ScanReport rep = r.scan();
  ASSERT_FALSE(rep.damage.empty());
  EXPECT_EQ(rep.damage.front().offset, at);
  EXPECT_EQ(rep.damage.front().resume, chunks[2].chunk_start_offset);
  EXPECT_EQ(rep.messages, 300u - sample.per_chunk.at(at));
  EXPECT_TRUE(rep.footer_ok);
}

TEST(McapRealFile, Nav2Rosbag2RecordingListsChannelsSchemasAndCounts) {
  if (!fs::exists(kNav2)) GTEST_SKIP() << kNav2 << " not present";
  McapReader r(kNav2);
  std::string why;
  ASSERT_TRUE(r.read_summary(&why)) << why;
  const auto& s = r.summary();
  EXPECT_EQ(s.profile, "ros2");
  ASSERT_TRUE(s.statistics);
  EXPECT_EQ(s.channels.size(), 4u);
  EXPECT_EQ(s.schemas.size(), 3u);
  EXPECT_EQ(s.chunk_indexes.size(), 1u);
  for (const auto& [id, c] : s.channels) {
    EXPECT_EQ(c.message_encoding, "cdr") << c.topic;
    EXPECT_TRUE(c.metadata.count("offered_qos_profiles")) << c.topic;
  }
  for (const auto& [id, sc] : s.schemas) EXPECT_EQ(sc.encoding, "ros2msg") << sc.name;
  // The linear scan (chunk CRC checked) and the indexed read agree with the file's own statistics.
  const ScanReport rep = r.scan();
  EXPECT_TRUE(rep.ok()) << (rep.damage.empty() ? "" : rep.damage[0].what);
  // rosbag2 (mcap go v1.8.0 / libmcap 1.4.0) stored 0 = "no CRC" for the chunk, data section and
  // summary: nothing to check, and the reader must not report those zeros as mismatches.
  EXPECT_EQ(rep.chunk_crcs_checked, 0u);
  EXPECT_FALSE(rep.summary_crc_checked);
  EXPECT_FALSE(rep.data_crc_checked);
  // Counts also reported by the reference reader @mcap/core (see the mcap_node_conformance test).
  std::map<std::string, uint64_t> by_topic;
  for (const auto& [id, n] : rep.channel_message_counts) by_topic[s.channels.at(id).topic] = n;
  const std::map<std::string, uint64_t> expected_counts = {
      {"/odom", 2639}, {"/tf", 5422}, {"/tf_static", 1}, {"/amcl_pose", 135}};
  EXPECT_EQ(by_topic, expected_counts);
  EXPECT_EQ(rep.compressions, std::set<std::string>{"zstd"});
  EXPECT_EQ(rep.messages, s.statistics->message_count);
  EXPECT_EQ(rep.channel_message_counts, s.statistics->channel_message_counts);
  uint64_t n = 0;
  r.read_messages({}, [&](const MessageView& m) {
    EXPECT_GE(m.size, 4u);
    EXPECT_EQ(m.data[0], 0x00);  // CDR encapsulation: 00 01 = little-endian plain CDR
    EXPECT_EQ(m.data[1], 0x01);
    return ++n, true;
  });
  EXPECT_EQ(n, s.statistics->message_count);
  EXPECT_GT(n, 0u);
}

TEST(McapRealFile, Nav2RewrittenByKestrelKeepsEveryMessage) {
  if (!fs::exists(kNav2)) GTEST_SKIP() << kNav2 << " not present";
  TempDir dir;
  McapReader in(kNav2);
  ASSERT_TRUE(in.read_summary());
  WriterOptions opt;
  opt.profile = "ros2";
  opt.chunk_size = 64 * 1024;
  std::vector<std::vector<uint8_t>> originals;
  {
    McapWriter out(dir.file("copy.mcap"), opt);
    std::map<uint16_t, uint16_t> schema_map, channel_map;
    for (const auto& [id, s] : in.summary().schemas) schema_map[id] = out.add_schema(s.name, s.encoding, s.data);
    for (const auto& [id, c] : in.summary().channels)
      channel_map[id] = out.add_channel(schema_map[c.schema_id], c.topic, c.message_encoding, c.metadata);
    in.read_messages({}, [&](const MessageView& m) {
      out.write(channel_map.at(m.channel->id), m.log_time_ns, m.publish_time_ns, m.data, m.size);
      originals.emplace_back(m.data, m.data + m.size);
      return true;
    });
  }
  McapReader copy(dir.file("copy.mcap"));
  ASSERT_TRUE(copy.read_summary());
  EXPECT_EQ(copy.summary().channels.size(), in.summary().channels.size());
  size_t i = 0;
  copy.read_messages({}, [&](const MessageView& m) {
    EXPECT_EQ(std::vector<uint8_t>(m.data, m.data + m.size), originals.at(i));
    return ++i, true;
  });
  EXPECT_EQ(i, originals.size());
  EXPECT_TRUE(copy.scan().ok());
}
