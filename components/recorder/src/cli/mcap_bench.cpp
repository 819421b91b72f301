// `kestrel bench mcap`: MCAP write/read throughput and CRC speed, against named baselines in
// the same run (medians over --repeat runs).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>

#include <fstream>
#include <sstream>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/recorder/mcap.h"

namespace {

using namespace kestrel::mcap;
using Clock = std::chrono::steady_clock;

double median_seconds(int repeat, const std::function<void()>& fn) {
  std::vector<double> t;
  for (int i = 0; i < repeat; ++i) {
    const auto t0 = Clock::now();
    fn();
    t.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

/// Camera-like payloads (smooth 8-bit rows with sensor noise), as a recorder would see them.
std::vector<std::vector<uint8_t>> make_payloads(size_t count, size_t bytes) {
  std::mt19937 rng(3);
  std::vector<std::vector<uint8_t>> out(count);
  for (auto& p : out) {
    p.resize(bytes);
    p[1] = 0x01;  // CDR LE encapsulation
    int v = 128;
    for (size_t i = 4; i < bytes; ++i) {
      v = std::clamp(v + static_cast<int>(rng() % 7) - 3, 0, 255);
      p[i] = static_cast<uint8_t>(v);
    }
  }
  return out;
}

int run_bench(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const bool as_json = args.flag("json");
  const int repeat = static_cast<int>(args.get_int("repeat", 5));
  const size_t messages = static_cast<size_t>(args.get_int("messages", 400));
  const size_t bytes = static_cast<size_t>(args.get_int("bytes", 64 * 1024));
  const std::string payload_files = args.get("payload", "");
  const int zstd_level = static_cast<int>(args.get_int("zstd-level", WriterOptions{}.zstd_level));
  args.reject_unknown();
  if (repeat < 1 || messages < 1 || bytes < 8) throw kestrel::cli::UsageError("--repeat, --messages >= 1, --bytes >= 8");
  auto payloads = make_payloads(messages, bytes);
  if (!payload_files.empty()) {
    // Real sensor bytes (e.g. uncompressed Middlebury TIFF/BMP images), cycled over the messages.
    std::vector<std::vector<uint8_t>> files;
    std::stringstream list(payload_files);
    for (std::string f; std::getline(list, f, ',');) {
      std::ifstream in(f, std::ios::binary);
      if (!in) throw kestrel::InputError(f, "--payload", "cannot read");
      std::vector<uint8_t> b{0x00, 0x01, 0x00, 0x00};  // CDR LE encapsulation header
      b.insert(b.end(), std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
      files.push_back(std::move(b));
    }
    for (size_t i = 0; i < messages; ++i) payloads[i] = files[i % files.size()];
  }
  double total_bytes = 0;
  for (const auto& p : payloads) total_bytes += static_cast<double>(p.size());
  const double mb = total_bytes / 1e6;
  const std::string dir = std::filesystem::temp_directory_path() / ("kestrel_bench_mcap_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  nlohmann::json j{{"messages", messages}, {"bytes_per_message", payloads[0].size()}, {"payload", payload_files.empty() ? "synthetic" : payload_files}, {"repeat", repeat},
                   {"payload_mb", mb}, {"zstd_level", zstd_level}, {"simd", "none (portable slicing-by-8 CRC table)"}};

  // CRC: slicing-by-8 vs. byte-at-a-time baseline.
  std::vector<uint8_t> blob;
  for (const auto& p : payloads) blob.insert(blob.end(), p.begin(), p.end());
  volatile uint32_t sink = 0;
  const double crc_fast = median_seconds(repeat, [&] { sink = sink + crc32(blob.data(), blob.size()); });
  const double crc_base = median_seconds(repeat, [&] { sink = sink + crc32_bytewise(0, blob.data(), blob.size()); });
  j["crc32"] = {{"slicing8_mb_s", mb / crc_fast}, {"baseline_bytewise_mb_s", mb / crc_base},
                {"speedup", crc_base / crc_fast}};

  // Writing: zstd chunks vs. the uncompressed-chunk baseline.
  auto write = [&](Compression c, const std::string& path) {
    WriterOptions o;
    o.compression = c;
    o.zstd_level = zstd_level;
    McapWriter w(path, o);
    const uint16_t ch = w.add_channel(w.add_schema("sensor_msgs/msg/Image", "ros2msg", std::string("uint8[] data\n")),
                                      "/camera", "cdr");
    for (size_t i = 0; i < payloads.size(); ++i) w.write(ch, 1000 + i * 50'000'000ull, 1000 + i, payloads[i]);
    w.close();
  };
  const std::string zpath = dir + "/zstd.mcap", npath = dir + "/none.mcap";
  const double w_zstd = median_seconds(repeat, [&] { write(Compression::kZstd, zpath); });
  const double w_none = median_seconds(repeat, [&] { write(Compression::kNone, npath); });
  const double zsize = static_cast<double>(std::filesystem::file_size(zpath));
  const double nsize = static_cast<double>(std::filesystem::file_size(npath));
  j["write"] = {{"zstd_mb_s", mb / w_zstd}, {"baseline_uncompressed_mb_s", mb / w_none},
                {"zstd_vs_baseline_time_ratio", w_zstd / w_none}, {"zstd_file_mb", zsize / 1e6},
                {"uncompressed_file_mb", nsize / 1e6}, {"compression_ratio", nsize / zsize}};

  // Reading the zstd file: indexed read vs. the linear (validating) scan baseline.
  uint64_t n = 0;
  const double r_index = median_seconds(repeat, [&] {
    McapReader r(zpath);
    r.read_summary();
    r.read_messages({}, [&](const MessageView&) { return ++n, true; });
  });
  const double r_scan = median_seconds(repeat, [&] {
    McapReader r(zpath);
    r.scan([&](const MessageView&) { return ++n, true; });
  });
  // A 5 % time window through the index vs. scanning everything.
  const uint64_t t_mid = 1000 + messages / 2 * 50'000'000ull;
  ReadFilter window;
  window.start_ns = t_mid;
  window.end_ns = t_mid + messages / 20 * 50'000'000ull;
  const double r_window = median_seconds(repeat, [&] {
    McapReader r(zpath);
    r.read_summary();
    r.read_messages(window, [&](const MessageView&) { return ++n, true; });
  });
  j["read"] = {{"indexed_mb_s", mb / r_index}, {"baseline_linear_scan_mb_s", mb / r_scan},
               {"indexed_vs_scan_time_ratio", r_index / r_scan},
               {"window_5pct_ms", r_window * 1e3}, {"window_vs_full_scan_time_ratio", r_window / r_scan}};
  std::filesystem::remove_all(dir);

  if (as_json) {
    std::cout << j.dump(2) << "\n";
    return kestrel::cli::kOk;
  }
  std::printf("kestrel bench mcap: %zu messages x %zu bytes (%.1f MB, %s), zstd level %d, median of %d\n", messages,
              payloads[0].size(), mb, payload_files.empty() ? "synthetic" : payload_files.c_str(), zstd_level, repeat);
  std::printf("  CRC-32   slicing-by-8 %8.0f MB/s | baseline byte-wise %8.0f MB/s | speed-up x%.2f\n",
              mb / crc_fast, mb / crc_base, crc_base / crc_fast);
  std::printf("  write    zstd         %8.0f MB/s | baseline no compr. %8.0f MB/s | time ratio %.2f, file %.1f vs %.1f MB (x%.2f)\n",
              mb / w_zstd, mb / w_none, w_zstd / w_none, zsize / 1e6, nsize / 1e6, nsize / zsize);
  std::printf("  read     indexed      %8.0f MB/s | baseline lin. scan %8.0f MB/s | time ratio %.2f\n", mb / r_index,
              mb / r_scan, r_index / r_scan);
  std::printf("  5%% time window via index: %.1f ms (%.3f of a full scan)\n", r_window * 1e3, r_window / r_scan);
  std::printf("  SIMD: none (portable table CRC)\n");
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("bench mcap", "MCAP write/read/CRC throughput vs. baselines (medians)",
                         "kestrel bench mcap [--messages 400] [--bytes 65536] [--zstd-level 3] [--payload F1,F2]\n"
                         "                  [--repeat 5] [--json]   (--payload: real files as message bytes)\n"
                         "  Baselines in the same run: byte-wise CRC, uncompressed chunks, linear scan.",
                         run_bench);
