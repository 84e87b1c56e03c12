// MCAP, the container of rosbag2 and Foxglove (specification: https://mcap.dev/spec, version 0).
// The writer produces a chunked file: header, schemas and channels up front, zstd-compressed chunks
// each followed by its message indexes, then the data end, a summary section (schemas, channels,
// chunk / attachment / metadata indexes, statistics), its summary offsets and the footer.
//
// Crash safety: a chunk is written whole, so a file cut anywhere (SIGKILL, power loss after the
// last sync) holds every message up to its last complete chunk; `recover` reads such a file as a
// streaming reader does and writes a complete one.
//
// Written here rather than taken from foxglove/mcap's C++ library: that library is not packaged in
// Debian and fetches its dependencies at build time; the format is small and fully specified.
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "msvs/hal/status.hpp"

namespace msvs::mcap {

enum Opcode : std::uint8_t {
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

inline constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

struct Schema {
  std::uint16_t id = 0;
  std::string name, encoding, data;
};

struct Channel {
  std::uint16_t id = 0, schema_id = 0;
  std::string topic, message_encoding;
  std::map<std::string, std::string> metadata;
};

struct WriterOptions {
  std::string profile;               // "" (custom JSON channels)
  std::string library = "msvs";      // the header's library string
  std::string compression = "zstd";  // "zstd" or "" (none)
  int zstd_level = 3;
  std::size_t chunk_bytes = 1u << 20;  // a chunk is closed at this uncompressed size
  bool sync_chunks = false;            // fdatasync after every chunk (power-loss safety)
};

struct WriterStats {
  std::uint64_t messages = 0, chunks = 0, bytes = 0;
};

class Writer {
 public:
  Writer() = default;
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;
  ~Writer();

  Status open(const std::string& path, const WriterOptions& opt);
  // Schemas and channels go to the data section at once (before any message that uses them).
  Status add_schema(const Schema& s);
  Status add_channel(const Channel& c);
  Status add_metadata(const std::string& name, const std::map<std::string, std::string>& kv);
  Status add_attachment(const std::string& name, const std::string& media_type, std::uint64_t log_time,
                        const std::string& data);
  // Buffered into the open chunk; the chunk is written when it reaches chunk_bytes.
  Status write_message(std::uint16_t channel, std::uint32_t sequence, std::uint64_t log_time,
                       std::uint64_t publish_time, const std::uint8_t* data, std::size_t n);
  // Writes the open chunk (and its message indexes) now: the point a reader recovers up to.
  Status flush_chunk();
  // Closes the file with its summary. Idempotent.
  Status close();
  [[nodiscard]] bool is_open() const { return fd_ >= 0; }
  [[nodiscard]] const WriterStats& stats() const { return stats_; }

 private:
  struct ChunkIndex {
    std::uint64_t start_time, end_time, offset, length;
    std::vector<std::pair<std::uint16_t, std::uint64_t>> index_offsets;
    std::uint64_t index_length, compressed_size, uncompressed_size;
  };
  Status put(const std::vector<std::uint8_t>& bytes);  // appends to the file (and the data CRC)
  Status put_record(std::uint8_t op, const std::vector<std::uint8_t>& body);

  int fd_ = -1;
  std::string path_;
  WriterOptions opt_;
  std::uint64_t offset_ = 0;
  std::uint32_t data_crc_ = 0;
  bool in_summary_ = false;
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  // The open chunk: its records, time span and per-channel (log time, offset) index.
  std::vector<std::uint8_t> chunk_;
  std::uint64_t chunk_start_ = 0, chunk_end_ = 0;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;
  std::vector<ChunkIndex> chunks_;
  std::vector<std::pair<std::uint64_t, std::uint64_t>> attachment_at_;  // (offset, length)
  std::vector<std::tuple<std::uint64_t, std::uint64_t, std::uint64_t, std::uint64_t, std::string, std::string>>
      attachments_;  // (offset, length, log_time, data_size, name, media type)
  std::vector<std::tuple<std::uint64_t, std::uint64_t, std::string>> metadata_;  // (offset, length, name)
  std::map<std::uint16_t, std::uint64_t> channel_counts_;
  std::uint64_t first_time_ = 0, last_time_ = 0;
  WriterStats stats_;
};

// What a streaming read of a (possibly cut) file found.
struct RecoverReport {
  std::uint64_t messages = 0, chunks = 0, schemas = 0, channels = 0;
  std::uint64_t good_bytes = 0;     // bytes up to the end of the last complete record used
  std::uint64_t dropped_bytes = 0;  // after it
  bool had_data_end = false;        // the data section was complete
  std::string stop_reason;          // why reading stopped ("end of file", "chunk cut at offset ...")
};

// Reads `in` as a streaming reader does, record by record (chunks decompressed and their CRC
// checked), up to its end or the first cut or corrupt record, and writes every message, schema,
// channel, metadata and attachment found to a complete file `out`.
Result<RecoverReport> recover(const std::string& in, const std::string& out);

// CRC-32 (ISO-HDLC, as zlib computes it), the checksum MCAP uses.
std::uint32_t crc32(std::uint32_t crc, const std::uint8_t* data, std::size_t n);

}  // namespace msvs::mcap
