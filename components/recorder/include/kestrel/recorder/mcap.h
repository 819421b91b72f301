// kestrel_mcap: a self-contained MCAP (https://mcap.dev/spec, major version 0) writer and reader.
//
// Written by Kestrel against the specification (no foxglove code is used). It is the storage
// layer of `kestrel record` / `kestrel play`; it contains no DDS code: callers hand it serialized
// messages (for DDS topics: the CDR bytes from dds_takecdr, including the 4-byte encapsulation
// header) and get them back unchanged.
//
// Time: every timestamp is an unsigned 64-bit count of nanoseconds (`*_ns`). The library does
// not interpret the epoch; Kestrel records wall-clock (UNIX epoch) log times.
//
// Files written by McapWriter (default options) are laid out as
//   Magic Header [Chunk MessageIndex*]* DataEnd Schema* Channel* Statistics ChunkIndex*
//   SummaryOffset* Footer Magic
// with CRC-32 (ISO-HDLC, as zlib's crc32) on the data section, the summary and every chunk.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace kestrel::mcap {

/// The 8 magic bytes that start and end every MCAP file.
extern const uint8_t kMagic[8];

/// Record opcodes of the MCAP specification.
enum class Opcode : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};
/// "Schema", "Chunk", ... or "unknown(0xNN)".
std::string opcode_name(uint8_t opcode);

/// CRC-32 (reflected polynomial 0xEDB88320, init/xorout 0xFFFFFFFF) as required by the spec.
/// `crc` is the running value returned by a previous call (0 to start). Slicing-by-8 table
/// implementation, portable C++ (no SIMD).
uint32_t crc32_update(uint32_t crc, const void* data, size_t size);
inline uint32_t crc32(const void* data, size_t size) { return crc32_update(0, data, size); }
/// Byte-at-a-time reference implementation (the baseline of `kestrel bench mcap`).
uint32_t crc32_bytewise(uint32_t crc, const void* data, size_t size);

struct Schema {
  uint16_t id = 0;       ///< Non-zero; 0 means "no schema" in Channel::schema_id.
  std::string name;      ///< e.g. "sensor_msgs/msg/Image" (ros2msg) or "sensor_msgs::msg::dds_::Image_" (omgidl)
  std::string encoding;  ///< "ros2msg", "ros2idl", "omgidl", ...
  std::vector<uint8_t> data;  ///< The schema text.
};

struct Channel {
  uint16_t id = 0;
  uint16_t schema_id = 0;        ///< 0 = schemaless.
  std::string topic;             ///< e.g. "/kestrel/stereo/left/image_raw"
  std::string message_encoding;  ///< "cdr" for DDS topics.
  std::map<std::string, std::string> metadata;  ///< ros2 profile: "offered_qos_profiles" (YAML text).
};

struct ChunkIndex {
  uint64_t message_start_time = 0;
  uint64_t message_end_time = 0;
  uint64_t chunk_start_offset = 0;  ///< File offset of the Chunk record's opcode byte.
  uint64_t chunk_length = 0;        ///< Bytes of the whole Chunk record (opcode + length + content).
  std::map<uint16_t, uint64_t> message_index_offsets;  ///< channel id -> file offset of its MessageIndex.
  uint64_t message_index_length = 0;
  std::string compression;
  uint64_t compressed_size = 0;
  uint64_t uncompressed_size = 0;
};

struct Statistics {
  uint64_t message_count = 0;
  uint16_t schema_count = 0;
  uint32_t channel_count = 0;
  uint32_t attachment_count = 0;
  uint32_t metadata_count = 0;
  uint32_t chunk_count = 0;
  uint64_t message_start_time = 0;
  uint64_t message_end_time = 0;
  std::map<uint16_t, uint64_t> channel_message_counts;
};

// ------------------------------------------------------------------------------------------
// Writer
// ------------------------------------------------------------------------------------------

enum class Compression { kNone, kZstd };

struct WriterOptions {
  /// Header.profile: "" (plain) or "ros2" (ROS 2 tools; requires cdr + ros2msg/ros2idl schemas).
  std::string profile = "";
  /// Header.library, identifies the writer.
  std::string library = "kestrel_mcap 0.1";
  /// Messages are grouped into chunks; a chunk is closed once its uncompressed records reach
  /// this many bytes. 0 writes no chunks (messages go straight to the data section, unindexed).
  uint64_t chunk_size = 1024 * 1024;
  Compression compression = Compression::kZstd;
  int zstd_level = 3;  ///< 1 (fast) .. 19 (small). 3 is zstd's default.
  /// Write a summary section (schemas, channels, statistics, chunk indexes, summary offsets).
  bool emit_summary = true;
  /// Write Message Index records after every chunk (needed for per-channel seeking).
  bool emit_message_indexes = true;
  /// Compute CRCs (data section, summary, chunks). Off writes 0 = "not available".
  bool emit_crcs = true;
};

/// Streams an MCAP file to disk. All methods are thread-safe (one internal mutex), so DDS
/// listener threads may call write() concurrently. Throws std::runtime_error on I/O errors and
/// std::invalid_argument on API misuse (unknown ids, write after close).
class McapWriter {
 public:
  McapWriter(const std::string& path, WriterOptions options = {});
  ~McapWriter();  ///< Calls close() (errors are logged, not thrown).
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// Registers a schema; returns its id (1, 2, ...). Identical (name, encoding, data) triples
  /// return the existing id.
  uint16_t add_schema(const std::string& name, const std::string& encoding, const std::vector<uint8_t>& data);
  uint16_t add_schema(const std::string& name, const std::string& encoding, const std::string& text);
  /// Registers a channel on `schema_id` (0 = none); returns its id (0, 1, ...).
  uint16_t add_channel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                       const std::map<std::string, std::string>& metadata = {});
  /// Appends one message. `sequence` is assigned per channel (0, 1, ...). Log times need not be
  /// monotonic (chunk/statistics time ranges are min/max).
  void write(uint16_t channel_id, uint64_t log_time_ns, uint64_t publish_time_ns, const uint8_t* data,
             size_t size);
  void write(uint16_t channel_id, uint64_t log_time_ns, uint64_t publish_time_ns,
             const std::vector<uint8_t>& bytes) {
    write(channel_id, log_time_ns, publish_time_ns, bytes.data(), bytes.size());
  }
  /// Adds a Metadata record (name + string map), e.g. recording parameters.
  void add_metadata(const std::string& name, const std::map<std::string, std::string>& values);
  /// Flushes the open chunk to disk (useful before a planned stop; a crash later loses only
  /// what was written after the last flush).
  void flush();
  /// Finishes the file (last chunk, DataEnd, summary, footer, magic). Idempotent.
  void close();

  const Statistics& statistics() const { return stats_; }
  uint64_t bytes_written() const { return file_offset_; }

 private:
  struct Impl;
  void write_raw(const uint8_t* data, size_t size);
  void finish_chunk();
  void append_record(std::vector<uint8_t>& out, Opcode op, const std::vector<uint8_t>& content);

  WriterOptions options_;
  std::unique_ptr<Impl> impl_;
  std::mutex mutex_;
  bool closed_ = false;
  uint64_t file_offset_ = 0;
  uint32_t data_crc_ = 0;
  Statistics stats_;
};

// ------------------------------------------------------------------------------------------
// Reader
// ------------------------------------------------------------------------------------------

/// One message handed to a reader callback. Pointers are valid only during the callback.
struct MessageView {
  const Channel* channel = nullptr;
  const Schema* schema = nullptr;  ///< nullptr when the channel is schemaless or its schema is unknown.
  uint32_t sequence = 0;
  uint64_t log_time_ns = 0;
  uint64_t publish_time_ns = 0;
  const uint8_t* data = nullptr;
  size_t size = 0;
  uint64_t chunk_offset = 0;  ///< File offset of the enclosing chunk (0 if not chunked).
};
/// Return false to stop the iteration early.
using MessageCallback = std::function<bool(const MessageView&)>;

struct ReadFilter {
  uint64_t start_ns = 0;                 ///< Inclusive.
  uint64_t end_ns = UINT64_MAX;          ///< Exclusive (UINT64_MAX = to the end).
  std::set<std::string> topics;          ///< Empty = all topics.
};

/// A damaged region found by a linear scan.
struct Damage {
  uint64_t offset = 0;  ///< File offset where the damage starts.
  uint64_t resume = 0;  ///< File offset where intact records resume (== file size if they never do).
  std::string what;     ///< e.g. "chunk at 1234: uncompressed CRC mismatch (stored 0x.., computed 0x..)"
};

struct ScanReport {
  uint64_t file_size = 0;
  std::string profile;
  std::string library;
  bool header_ok = false;
  bool footer_ok = false;     ///< Footer + trailing magic present and parseable.
  bool data_end_seen = false;
  bool truncated = false;     ///< The file ends inside a record / before the footer.
  uint64_t messages = 0;      ///< Intact messages found (matching the filter).
  uint64_t orphan_messages = 0;  ///< Intact messages whose Channel record was lost (not delivered).
  uint64_t chunks_ok = 0;
  uint64_t chunks_bad = 0;
  std::set<std::string> compressions;  ///< Compression names seen in chunks ("" = uncompressed).
  std::map<uint16_t, uint64_t> channel_message_counts;
  uint64_t message_start_time = UINT64_MAX;
  uint64_t message_end_time = 0;
  // CRC checks: *_checked is false when the file stores 0 ("not available").
  bool data_crc_checked = false, data_crc_ok = false;
  bool summary_crc_checked = false, summary_crc_ok = false;
  uint64_t chunk_crcs_checked = 0;
  std::vector<Damage> damage;  ///< Empty for an intact file. First entry = first damage.
  bool ok() const { return damage.empty() && header_ok && footer_ok; }
};

/// What the summary section says (when the file has one and it is intact).
struct Summary {
  std::string profile, library;
  std::map<uint16_t, Schema> schemas;
  std::map<uint16_t, Channel> channels;
  std::vector<ChunkIndex> chunk_indexes;
  std::optional<Statistics> statistics;
  uint64_t metadata_count = 0;
  uint64_t attachment_count = 0;
};

/// Reads an MCAP file with positioned reads (the file is not loaded whole).
/// Bad input (not an MCAP file, unreadable) throws kestrel::InputError naming the file.
class McapReader {
 public:
  explicit McapReader(const std::string& path);
  ~McapReader();
  McapReader(const McapReader&) = delete;
  McapReader& operator=(const McapReader&) = delete;

  const std::string& path() const { return path_; }
  uint64_t file_size() const { return size_; }

  /// Reads header, footer and summary. Returns false (and sets `why`) when the file has no
  /// usable summary (unindexed, truncated, summary CRC mismatch); use scan() then.
  bool read_summary(std::string* why = nullptr);
  const Summary& summary() const { return summary_; }

  /// Indexed read: seeks only to the chunks overlapping the filter's time range that hold the
  /// filter's topics, and delivers matching messages in log-time order (ties: file order).
  /// Requires read_summary() == true; throws kestrel::InputError when a selected chunk is corrupt.
  void read_messages(const ReadFilter& filter, const MessageCallback& callback);

  /// Linear scan from the start that never throws on damage: validates every record, checks all
  /// CRCs, delivers every intact message in file order, records where damage starts, and after a
  /// damaged region resynchronises on the next chunk whose CRC checks. Schemas and channels come
  /// from the records seen so far, completed by the summary if it is intact.
  ScanReport scan(const MessageCallback& callback = nullptr, const ReadFilter& filter = {});

  /// Schemas/channels known after scan() (from the data section and, if intact, the summary).
  const std::map<uint16_t, Schema>& scanned_schemas() const { return scan_schemas_; }
  const std::map<uint16_t, Channel>& scanned_channels() const { return scan_channels_; }

 private:
  bool read_at(uint64_t offset, void* out, size_t size) const;
  int fd_ = -1;
  std::string path_;
  uint64_t size_ = 0;
  Summary summary_;
  bool summary_ok_ = false;
  std::map<uint16_t, Schema> scan_schemas_;
  std::map<uint16_t, Channel> scan_channels_;
};

}  // namespace kestrel::mcap
