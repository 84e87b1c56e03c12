#include "msvs/drivers/mcap.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>
#include <zstd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>

namespace msvs::mcap {

std::uint32_t crc32(std::uint32_t crc, const std::uint8_t* data, std::size_t n) {
  while (n > 0) {
    const auto k = static_cast<uInt>(std::min<std::size_t>(n, 1u << 30));
    crc = static_cast<std::uint32_t>(::crc32(crc, data, k));
    data += k;
    n -= k;
  }
  return crc;
}

namespace {

// Little-endian serialisation of MCAP's primitive types (spec "Serialization").
struct Out {
  std::vector<std::uint8_t> b;
  template <typename T>
  void le(T v) {
    for (std::size_t i = 0; i < sizeof(T); ++i)
      b.push_back(static_cast<std::uint8_t>(static_cast<std::uint64_t>(v) >> (8 * i)));
  }
  void u8(std::uint8_t v) { b.push_back(v); }
  void u16(std::uint16_t v) { le(v); }
  void u32(std::uint32_t v) { le(v); }
  void u64(std::uint64_t v) { le(v); }
  void raw(const void* p, std::size_t n) {
    const auto* c = static_cast<const std::uint8_t*>(p);
    b.insert(b.end(), c, c + n);
  }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
  void map(const std::map<std::string, std::string>& m) {
    Out o;
    for (const auto& [k, v] : m) {
      o.str(k);
      o.str(v);
    }
    u32(static_cast<std::uint32_t>(o.b.size()));
    raw(o.b.data(), o.b.size());
  }
};

std::vector<std::uint8_t> record(std::uint8_t op, const std::vector<std::uint8_t>& body) {
  Out o;
  o.u8(op);
  o.u64(body.size());
  o.raw(body.data(), body.size());
  return std::move(o.b);
}

std::vector<std::uint8_t> schema_body(const Schema& s) {
  Out o;
  o.u16(s.id);
  o.str(s.name);
  o.str(s.encoding);
  o.str(s.data);
  return std::move(o.b);
}

std::vector<std::uint8_t> channel_body(const Channel& c) {
  Out o;
  o.u16(c.id);
  o.u16(c.schema_id);
  o.str(c.topic);
  o.str(c.message_encoding);
  o.map(c.metadata);
  return std::move(o.b);
}

Error io_error(const std::string& path, const char* what) {
  return runtime_error(path + ": " + what + ": " + std::strerror(errno));
}

}  // namespace

Writer::~Writer() { (void)close(); }

Status Writer::put(const std::vector<std::uint8_t>& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t k = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) return io_error(path_, "write");
    done += static_cast<std::size_t>(k);
  }
  if (!in_summary_) data_crc_ = crc32(data_crc_, bytes.data(), bytes.size());
  offset_ += bytes.size();
  stats_.bytes = offset_;
  return ok_status();
}

Status Writer::put_record(std::uint8_t op, const std::vector<std::uint8_t>& body) { return put(record(op, body)); }

Status Writer::open(const std::string& path, const WriterOptions& opt) {
  if (fd_ >= 0) return bad_input("mcap: " + path_ + " is already open");
  if (opt.compression != "zstd" && !opt.compression.empty())
    return bad_input("mcap: compression '" + opt.compression + "' (expected zstd or none)");
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) return io_error(path, "cannot create");
  path_ = path;
  opt_ = opt;
  Out h;
  h.str(opt.profile);
  h.str(opt.library);
  std::vector<std::uint8_t> head(std::begin(kMagic), std::end(kMagic));
  const std::vector<std::uint8_t> r = record(kHeader, h.b);
  head.insert(head.end(), r.begin(), r.end());
  return put(head);
}

Status Writer::add_schema(const Schema& s) {
  if (fd_ < 0) return bad_input("mcap: not open");
  schemas_.push_back(s);
  return put_record(kSchema, schema_body(s));
}

Status Writer::add_channel(const Channel& c) {
  if (fd_ < 0) return bad_input("mcap: not open");
  channels_.push_back(c);
  return put_record(kChannel, channel_body(c));
}

Status Writer::add_metadata(const std::string& name, const std::map<std::string, std::string>& kv) {
  if (fd_ < 0) return bad_input("mcap: not open");
  Out o;
  o.str(name);
  o.map(kv);
  const std::vector<std::uint8_t> r = record(kMetadata, o.b);
  metadata_.emplace_back(offset_, r.size(), name);
  return put(r);
}

Status Writer::add_attachment(const std::string& name, const std::string& media_type, std::uint64_t log_time,
                              const std::string& data) {
  if (fd_ < 0) return bad_input("mcap: not open");
  Out o;
  o.u64(log_time);
  o.u64(log_time);  // create time
  o.str(name);
  o.str(media_type);
  o.u64(data.size());
  o.raw(data.data(), data.size());
  o.u32(crc32(0, o.b.data(), o.b.size()));
  const std::vector<std::uint8_t> r = record(kAttachment, o.b);
  attachments_.emplace_back(offset_, r.size(), log_time, data.size(), name, media_type);
  return put(r);
}

Status Writer::write_message(std::uint16_t channel, std::uint32_t sequence, std::uint64_t log_time,
                             std::uint64_t publish_time, const std::uint8_t* data, std::size_t n) {
  if (fd_ < 0) return bad_input("mcap: not open");
  if (chunk_.empty()) chunk_start_ = chunk_end_ = log_time;
  chunk_start_ = std::min(chunk_start_, log_time);
  chunk_end_ = std::max(chunk_end_, log_time);
  chunk_index_[channel].emplace_back(log_time, chunk_.size());
  Out o;
  o.b.swap(chunk_);
  o.u8(kMessage);
  o.u64(2 + 4 + 8 + 8 + n);
  o.u16(channel);
  o.u32(sequence);
  o.u64(log_time);
  o.u64(publish_time);
  o.raw(data, n);
  o.b.swap(chunk_);
  if (stats_.messages == 0) first_time_ = last_time_ = log_time;
  first_time_ = std::min(first_time_, log_time);
  last_time_ = std::max(last_time_, log_time);
  ++stats_.messages;
  ++channel_counts_[channel];
  if (chunk_.size() >= opt_.chunk_bytes) return flush_chunk();
  return ok_status();
}

Status Writer::flush_chunk() {
  if (fd_ < 0 || chunk_.empty()) return ok_status();
  std::vector<std::uint8_t> packed;
  if (opt_.compression == "zstd") {
    packed.resize(ZSTD_compressBound(chunk_.size()));
    const std::size_t k = ZSTD_compress(packed.data(), packed.size(), chunk_.data(), chunk_.size(), opt_.zstd_level);
    if (ZSTD_isError(k) != 0u) return runtime_error(std::string("mcap: zstd: ") + ZSTD_getErrorName(k));
    packed.resize(k);
  } else {
    packed = chunk_;
  }
  Out c;
  c.u64(chunk_start_);
  c.u64(chunk_end_);
  c.u64(chunk_.size());
  c.u32(crc32(0, chunk_.data(), chunk_.size()));
  c.str(opt_.compression);
  c.u64(packed.size());
  c.raw(packed.data(), packed.size());
  const std::vector<std::uint8_t> rec = record(kChunk, c.b);
  ChunkIndex ci{chunk_start_, chunk_end_, offset_, rec.size(), {}, 0, packed.size(), chunk_.size()};
  // The chunk and its message indexes in one write: a cut file holds both or neither.
  std::vector<std::uint8_t> all = rec;
  for (const auto& [ch, entries] : chunk_index_) {
    ci.index_offsets.emplace_back(ch, offset_ + all.size());
    Out m;
    m.u16(ch);
    m.u32(static_cast<std::uint32_t>(entries.size() * 16));
    for (const auto& [t, off] : entries) {
      m.u64(t);
      m.u64(off);
    }
    const std::vector<std::uint8_t> r = record(kMessageIndex, m.b);
    all.insert(all.end(), r.begin(), r.end());
  }
  ci.index_length = all.size() - rec.size();
  chunks_.push_back(std::move(ci));
  chunk_.clear();
  chunk_index_.clear();
  ++stats_.chunks;
  if (Status st = put(all); !st) return st;
  if (opt_.sync_chunks && ::fdatasync(fd_) != 0) return io_error(path_, "fdatasync");
  return ok_status();
}

Status Writer::close() {
  if (fd_ < 0) return ok_status();
  Status st = flush_chunk();
  if (st) {
    Out d;
    d.u32(data_crc_);
    st = put_record(kDataEnd, d.b);
  }
  // The summary section, group by group, and the offsets of the groups.
  const std::uint64_t summary_start = offset_;
  std::uint32_t summary_crc = 0;
  in_summary_ = true;
  std::vector<std::uint8_t> sum;
  std::vector<std::tuple<std::uint8_t, std::uint64_t, std::uint64_t>> groups;
  auto group = [&](std::uint8_t op, const std::vector<std::vector<std::uint8_t>>& bodies) {
    if (bodies.empty()) return;
    const std::uint64_t at = summary_start + sum.size();
    for (const auto& b : bodies) {
      const std::vector<std::uint8_t> r = record(op, b);
      sum.insert(sum.end(), r.begin(), r.end());
    }
    groups.emplace_back(op, at, summary_start + sum.size() - at);
  };
  std::vector<std::vector<std::uint8_t>> bodies;
  for (const Schema& s : schemas_) bodies.push_back(schema_body(s));
  group(kSchema, bodies);
  bodies.clear();
  for (const Channel& c : channels_) bodies.push_back(channel_body(c));
  group(kChannel, bodies);
  bodies.clear();
  for (const ChunkIndex& ci : chunks_) {
    Out o;
    o.u64(ci.start_time);
    o.u64(ci.end_time);
    o.u64(ci.offset);
    o.u64(ci.length);
    o.u32(static_cast<std::uint32_t>(ci.index_offsets.size() * 10));
    for (const auto& [ch, off] : ci.index_offsets) {
      o.u16(ch);
      o.u64(off);
    }
    o.u64(ci.index_length);
    o.str(opt_.compression);
    o.u64(ci.compressed_size);
    o.u64(ci.uncompressed_size);
    bodies.push_back(std::move(o.b));
  }
  group(kChunkIndex, bodies);
  bodies.clear();
  for (const auto& [off, len, t, size, name, media] : attachments_) {
    Out o;
    o.u64(off);
    o.u64(len);
    o.u64(t);
    o.u64(t);
    o.u64(size);
    o.str(name);
    o.str(media);
    bodies.push_back(std::move(o.b));
  }
  group(kAttachmentIndex, bodies);
  bodies.clear();
  for (const auto& [off, len, name] : metadata_) {
    Out o;
    o.u64(off);
    o.u64(len);
    o.str(name);
    bodies.push_back(std::move(o.b));
  }
  group(kMetadataIndex, bodies);
  bodies.clear();
  {
    Out o;
    o.u64(stats_.messages);
    o.u16(static_cast<std::uint16_t>(schemas_.size()));
    o.u32(static_cast<std::uint32_t>(channels_.size()));
    o.u32(static_cast<std::uint32_t>(attachments_.size()));
    o.u32(static_cast<std::uint32_t>(metadata_.size()));
    o.u32(static_cast<std::uint32_t>(chunks_.size()));
    o.u64(first_time_);
    o.u64(last_time_);
    o.u32(static_cast<std::uint32_t>(channel_counts_.size() * 10));
    for (const auto& [ch, n] : channel_counts_) {
      o.u16(ch);
      o.u64(n);
    }
    bodies.push_back(std::move(o.b));
  }
  group(kStatistics, bodies);
  const std::uint64_t offsets_start = summary_start + sum.size();
  for (const auto& [op, at, len] : groups) {
    Out o;
    o.u8(op);
    o.u64(at);
    o.u64(len);
    const std::vector<std::uint8_t> r = record(kSummaryOffset, o.b);
    sum.insert(sum.end(), r.begin(), r.end());
  }
  // The footer; its CRC covers the summary section and the footer up to the CRC field.
  Out f;
  f.u8(kFooter);
  f.u64(8 + 8 + 4);
  f.u64(summary_start);
  f.u64(offsets_start);
  sum.insert(sum.end(), f.b.begin(), f.b.end());
  summary_crc = crc32(0, sum.data(), sum.size());
  Out tail;
  tail.u32(summary_crc);
  tail.raw(kMagic, sizeof kMagic);
  sum.insert(sum.end(), tail.b.begin(), tail.b.end());
  if (st) st = put(sum);
  if (st && opt_.sync_chunks && ::fdatasync(fd_) != 0) st = io_error(path_, "fdatasync");
  if (::close(fd_) != 0 && st) st = io_error(path_, "close");
  fd_ = -1;
  return st;
}

namespace {

constexpr std::uint64_t kMaxChunkBytes = 256ull << 20;

// Bounds-checked little-endian reader over one record's body.
struct In {
  const std::uint8_t* p;
  std::size_t n, at = 0;
  bool ok = true;
  template <typename T>
  T le() {
    if (n - at < sizeof(T)) {
      ok = false;
      at = n;
      return T{};
    }
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<std::uint64_t>(p[at + i]) << (8 * i);
    at += sizeof(T);
    return static_cast<T>(v);
  }
  std::string bytes(std::uint64_t k) {
    if (n - at < k) {
      ok = false;
      at = n;
      return {};
    }
    std::string s(reinterpret_cast<const char*>(p + at), static_cast<std::size_t>(k));
    at += static_cast<std::size_t>(k);
    return s;
  }
  std::string str() { return bytes(le<std::uint32_t>()); }
  std::map<std::string, std::string> map() {
    const auto len = le<std::uint32_t>();
    std::map<std::string, std::string> m;
    const std::size_t end = at + len;
    if (end > n) {
      ok = false;
      return m;
    }
    while (ok && at < end) {
      std::string k = str();
      m[k] = str();
    }
    return m;
  }
};

// The records of one copy: messages found inside and outside chunks go to the writer.
struct Copier {
  Writer& w;
  RecoverReport& rep;
  Status record(std::uint8_t op, const std::uint8_t* body, std::size_t n, bool& stop);
  Status chunk(const std::uint8_t* body, std::size_t n, std::string& why);
};

Status Copier::record(std::uint8_t op, const std::uint8_t* body, std::size_t n, bool& stop) {
  In in{body, n};
  switch (op) {
    case kSchema: {
      Schema s;
      s.id = in.le<std::uint16_t>();
      s.name = in.str();
      s.encoding = in.str();
      s.data = in.str();
      if (!in.ok) break;
      ++rep.schemas;
      return w.add_schema(s);
    }
    case kChannel: {
      Channel c;
      c.id = in.le<std::uint16_t>();
      c.schema_id = in.le<std::uint16_t>();
      c.topic = in.str();
      c.message_encoding = in.str();
      c.metadata = in.map();
      if (!in.ok) break;
      ++rep.channels;
      return w.add_channel(c);
    }
    case kMessage: {
      const auto ch = in.le<std::uint16_t>();
      const auto seq = in.le<std::uint32_t>();
      const auto lt = in.le<std::uint64_t>();
      const auto pt = in.le<std::uint64_t>();
      if (!in.ok) break;
      ++rep.messages;
      return w.write_message(ch, seq, lt, pt, body + in.at, n - in.at);
    }
    case kMetadata: {
      std::string name = in.str();
      auto kv = in.map();
      if (!in.ok) break;
      return w.add_metadata(name, kv);
    }
    case kAttachment: {
      const auto lt = in.le<std::uint64_t>();
      (void)in.le<std::uint64_t>();
      std::string name = in.str();
      std::string media = in.str();
      std::string data = in.bytes(in.le<std::uint64_t>());
      const auto crc = in.le<std::uint32_t>();
      if (!in.ok || (crc != 0 && crc != crc32(0, body, n - 4))) break;
      return w.add_attachment(name, media, lt, data);
    }
    case kDataEnd:
      rep.had_data_end = true;
      stop = true;
      return ok_status();
    default:
      return ok_status();  // indexes and the summary are rebuilt by the writer
  }
  return bad_input("malformed record (opcode " + std::to_string(op) + ")");
}

Status Copier::chunk(const std::uint8_t* body, std::size_t n, std::string& why) {
  In in{body, n};
  (void)in.le<std::uint64_t>();
  (void)in.le<std::uint64_t>();
  const auto usize = in.le<std::uint64_t>();
  const auto ucrc = in.le<std::uint32_t>();
  const std::string comp = in.str();
  const auto csize = in.le<std::uint64_t>();
  if (!in.ok || csize != n - in.at) return bad_input(why = "malformed chunk header");
  // Checked before anything is allocated: a size the chunk's own zstd frame does not declare, or
  // beyond what a recorder writes (chunks close at a few MiB), is a corrupt chunk.
  if (usize > kMaxChunkBytes) return bad_input(why = "chunk of " + std::to_string(usize) + " bytes");
  if (comp == "zstd" && ZSTD_getFrameContentSize(body + in.at, static_cast<std::size_t>(csize)) != usize)
    return bad_input(why = "chunk size does not match its zstd frame");
  if (comp.empty() && csize != usize) return bad_input(why = "uncompressed chunk size mismatch");
  std::vector<std::uint8_t> raw(static_cast<std::size_t>(usize));
  if (comp == "zstd") {
    const std::size_t k = ZSTD_decompress(raw.data(), raw.size(), body + in.at, static_cast<std::size_t>(csize));
    if (ZSTD_isError(k) != 0u || k != usize) return bad_input(why = "chunk does not decompress (zstd)");
  } else if (comp.empty()) {
    std::memcpy(raw.data(), body + in.at, raw.size());
  } else {
    return bad_input(why = "chunk compression '" + comp + "' not supported");
  }
  if (ucrc != 0 && ucrc != crc32(0, raw.data(), raw.size())) return bad_input(why = "chunk CRC mismatch");
  std::size_t at = 0;
  bool stop = false;
  while (at < raw.size()) {
    if (raw.size() - at < 9) return bad_input(why = "record cut inside a chunk");
    In h{raw.data() + at, 9};
    const auto op = h.le<std::uint8_t>();
    const auto len = h.le<std::uint64_t>();
    if (len > raw.size() - at - 9) return bad_input(why = "record cut inside a chunk");
    if (Status st = record(op, raw.data() + at + 9, static_cast<std::size_t>(len), stop); !st) {
      why = st.error().message;
      return st;
    }
    at += 9 + static_cast<std::size_t>(len);
  }
  return ok_status();
}

}  // namespace

Result<RecoverReport> recover(const std::string& in_path, const std::string& out_path) {
  std::ifstream f(in_path, std::ios::binary);
  if (!f) return bad_input(in_path + ": cannot open");
  const std::vector<std::uint8_t> data((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (data.size() < 8 || std::memcmp(data.data(), kMagic, 8) != 0)
    return bad_input(in_path + ": not an MCAP file (magic)");
  RecoverReport rep;
  std::size_t at = 8;
  WriterOptions opt;
  bool header = false;
  Writer w;
  Copier cp{w, rep};
  rep.stop_reason = "end of file";
  while (at < data.size()) {
    if (data.size() - at < 9) {
      rep.stop_reason = "record header cut at offset " + std::to_string(at);
      break;
    }
    In h{data.data() + at, 9};
    const auto op = h.le<std::uint8_t>();
    const auto len = h.le<std::uint64_t>();
    if (len > data.size() - at - 9) {
      rep.stop_reason = "record (opcode " + std::to_string(op) + ") cut at offset " + std::to_string(at);
      break;
    }
    const std::uint8_t* body = data.data() + at + 9;
    const auto n = static_cast<std::size_t>(len);
    if (!header) {
      In b{body, n};
      opt.profile = b.str();
      opt.library = b.str();
      if (op != kHeader || !b.ok) return bad_input(in_path + ": the first record is not a header");
      opt.library += " (recovered by msvs)";
      if (Status st = w.open(out_path, opt); !st) return st.error();
      header = true;
    } else if (op == kChunk) {
      std::string why;
      if (!cp.chunk(body, n, why)) {
        rep.stop_reason = why + " at offset " + std::to_string(at);
        break;
      }
      ++rep.chunks;
    } else {
      bool stop = false;
      if (Status st = cp.record(op, body, n, stop); !st) {
        if (st.error().kind == ErrorKind::kRuntime) return st.error();
        rep.stop_reason = st.error().message + " at offset " + std::to_string(at);
        break;
      }
      if (stop) {
        rep.stop_reason = "data end";
        at += 9 + n;
        break;
      }
    }
    at += 9 + n;
  }
  rep.good_bytes = at;
  rep.dropped_bytes = rep.had_data_end ? 0 : data.size() - at;
  if (!header) return bad_input(in_path + ": no header record");
  if (Status st = w.close(); !st) return st.error();
  return rep;
}

}  // namespace msvs::mcap
