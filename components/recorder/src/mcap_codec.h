// Internal: little-endian field encoding/decoding of MCAP record contents.
#pragma once

#include <cstdint>
#include <cstring>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "kestrel/recorder/mcap.h"

namespace kestrel::mcap::detail {

/// A record whose content does not parse (too short, length field past the end, ...).
struct ParseError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Encoder {
 public:
  explicit Encoder(std::vector<uint8_t>& out) : out_(out) {}
  void u8(uint8_t v) { out_.push_back(v); }
  void u16(uint16_t v) { le(v, 2); }
  void u32(uint32_t v) { le(v, 4); }
  void u64(uint64_t v) { le(v, 8); }
  void bytes(const void* data, size_t size) {
    const auto* p = static_cast<const uint8_t*>(data);
    out_.insert(out_.end(), p, p + size);
  }
  void str(const std::string& s) {
    u32(static_cast<uint32_t>(s.size()));
    bytes(s.data(), s.size());
  }
  void string_map(const std::map<std::string, std::string>& m);
  void u16_u64_map(const std::map<uint16_t, uint64_t>& m);

 private:
  void le(uint64_t v, int n) {
    for (int i = 0; i < n; ++i) out_.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  std::vector<uint8_t>& out_;
};

class Decoder {
 public:
  Decoder(const uint8_t* data, size_t size, const char* record) : p_(data), end_(data + size), record_(record) {}
  uint8_t u8() { return static_cast<uint8_t>(le(1)); }
  uint16_t u16() { return static_cast<uint16_t>(le(2)); }
  uint32_t u32() { return static_cast<uint32_t>(le(4)); }
  uint64_t u64() { return le(8); }
  std::string str(const char* field) {
    const uint32_t n = u32();
    need(n, field);
    std::string s(reinterpret_cast<const char*>(p_), n);
    p_ += n;
    return s;
  }
  /// A u32- or u64-length-prefixed byte array; returns a pointer into the buffer.
  const uint8_t* blob(uint64_t n, const char* field) {
    need(n, field);
    const uint8_t* q = p_;
    p_ += n;
    return q;
  }
  std::map<std::string, std::string> string_map(const char* field);
  std::map<uint16_t, uint64_t> u16_u64_map(const char* field);
  size_t remaining() const { return static_cast<size_t>(end_ - p_); }
  const uint8_t* pos() const { return p_; }

 private:
  void need(uint64_t n, const char* field) {
    if (n > remaining())
      throw ParseError(std::string(record_) + "." + field + ": length " + std::to_string(n) +
                       " exceeds the " + std::to_string(remaining()) + " bytes left in the record");
  }
  uint64_t le(int n) {
    need(static_cast<uint64_t>(n), "field");
    uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<uint64_t>(p_[i]) << (8 * i);
    p_ += n;
    return v;
  }
  const uint8_t* p_;
  const uint8_t* end_;
  const char* record_;
};

inline uint64_t load_u64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(p[i]) << (8 * i);
  return v;
}

// Record content codecs (content = the bytes after opcode + u64 length).
void encode_schema(std::vector<uint8_t>& out, const Schema& s);
void encode_channel(std::vector<uint8_t>& out, const Channel& c);
void encode_chunk_index(std::vector<uint8_t>& out, const ChunkIndex& c);
void encode_statistics(std::vector<uint8_t>& out, const Statistics& s);
Schema decode_schema(const uint8_t* data, size_t size);
Channel decode_channel(const uint8_t* data, size_t size);
ChunkIndex decode_chunk_index(const uint8_t* data, size_t size);
Statistics decode_statistics(const uint8_t* data, size_t size);

struct MessageHeader {
  uint16_t channel_id;
  uint32_t sequence;
  uint64_t log_time;
  uint64_t publish_time;
  const uint8_t* data;
  size_t size;
};
MessageHeader decode_message(const uint8_t* data, size_t size);

struct ChunkHeader {
  uint64_t message_start_time;
  uint64_t message_end_time;
  uint64_t uncompressed_size;
  uint32_t uncompressed_crc;
  std::string compression;
  const uint8_t* records;
  uint64_t records_size;
};
ChunkHeader decode_chunk(const uint8_t* data, size_t size);

/// Decompresses a chunk's records ("" or "zstd"); throws ParseError on failure or size mismatch.
std::vector<uint8_t> decompress(const ChunkHeader& chunk);
/// Compresses with zstd at `level`.
std::vector<uint8_t> zstd_compress(const uint8_t* data, size_t size, int level);

}  // namespace kestrel::mcap::detail
