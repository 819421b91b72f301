// Writes a multi-channel ros2-profile MCAP with Kestrel and the counts a reader must find,
// for the @mcap/core conformance test. Usage: mcap_write_sample OUT.mcap EXPECTED.json [zstd|none]
#include <cstdio>
#include <fstream>
#include <random>
#include <string>

#include <nlohmann/json.hpp>

#include "kestrel/recorder/mcap.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s OUT.mcap EXPECTED.json [zstd|none]\n", argv[0]);
    return 2;
  }
  using namespace kestrel::mcap;
  WriterOptions opt;
  opt.profile = "ros2";
  opt.chunk_size = 16 * 1024;
  opt.compression = (argc > 3 && std::string(argv[3]) == "none") ? Compression::kNone : Compression::kZstd;
  McapWriter w(argv[1], opt);
  const std::string qos = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n";
  struct Topic {
    const char* topic;
    const char* type;
    const char* msg;
    int every;
    size_t bytes;
  };
  const Topic topics[] = {
      {"/kestrel/vo/pose", "geometry_msgs/msg/PoseStamped",
       "std_msgs/Header header\ngeometry_msgs/Pose pose\n", 1, 64},
      {"/kestrel/stereo/left/image_raw", "sensor_msgs/msg/Image",
       "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
       5, 6000},
      {"/kestrel/planner/status", "std_msgs/msg/String", "string data\n", 20, 24},
  };
  nlohmann::json expected = {{"profile", "ros2"}, {"channels", nlohmann::json::array()}};
  std::mt19937 rng(42);
  std::vector<uint16_t> ids;
  for (const auto& t : topics) {
    const uint16_t sid = w.add_schema(t.type, "ros2msg", std::string(t.msg));
    ids.push_back(w.add_channel(sid, t.topic, "cdr", {{"offered_qos_profiles", qos}}));
  }
  std::vector<uint64_t> counts(ids.size(), 0);
  const uint64_t t0 = 1765000000000000000ull;
  for (int i = 0; i < 400; ++i) {
    for (size_t k = 0; k < ids.size(); ++k) {
      if (i % topics[k].every != 0) continue;
      std::vector<uint8_t> payload(topics[k].bytes);
      payload[0] = 0x00;  // CDR little-endian encapsulation header
      payload[1] = 0x01;
      for (size_t b = 4; b < payload.size(); ++b) payload[b] = static_cast<uint8_t>(rng() & 0x3F);
      const uint64_t t = t0 + static_cast<uint64_t>(i) * 50'000'000ull + k;
      w.write(ids[k], t, t - 1000, payload);
      ++counts[k];
    }
  }
  w.close();
  uint64_t total = 0;
  for (size_t k = 0; k < ids.size(); ++k) {
    total += counts[k];
    expected["channels"].push_back({{"topic", topics[k].topic},
                                    {"schema", topics[k].type},
                                    {"schema_encoding", "ros2msg"},
                                    {"message_encoding", "cdr"},
                                    {"metadata", {{"offered_qos_profiles", qos}}},
                                    {"messages", counts[k]}});
  }
  expected["messages"] = total;
  expected["chunks"] = w.statistics().chunk_count;
  std::ofstream(argv[2]) << expected.dump(2) << "\n";
  return 0;
}
