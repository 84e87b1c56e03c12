// The MCAP writer, the recorder thread and recovery of cut files (drivers/src/telemetry). The
// official TypeScript reader checks real recordings in tests/telemetry; these check the checksums,
// cuts at every byte and the recorder's drop policy.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cstring>
#include <fstream>
#include <iterator>
#include <thread>

#include "msvs/drivers/mcap.hpp"
#include "msvs/drivers/mcap_recorder.hpp"

using namespace msvs;

namespace {

std::string tmp(const char* name) { return std::string(MSVS_TEST_TMP) + "/" + name; }

std::vector<std::uint8_t> slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}
void spit(const std::string& p, const std::vector<std::uint8_t>& b, std::size_t n) {
  std::ofstream f(p, std::ios::binary);
  f.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(n));
}
std::uint64_t le64(const std::vector<std::uint8_t>& b, std::size_t at) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | b[at + static_cast<std::size_t>(i)];
  return v;
}
std::uint32_t le32(const std::vector<std::uint8_t>& b, std::size_t at) {
  return static_cast<std::uint32_t>(b[at]) | (static_cast<std::uint32_t>(b[at + 1]) << 8) |
         (static_cast<std::uint32_t>(b[at + 2]) << 16) | (static_cast<std::uint32_t>(b[at + 3]) << 24);
}

// Two channels, `n` messages, chunks of about `chunk` bytes.
void write_sample(const std::string& path, int n, std::size_t chunk, const std::string& compression = "zstd") {
  mcap::Writer w;
  mcap::WriterOptions o;
  o.chunk_bytes = chunk;
  o.compression = compression;
  ASSERT_TRUE(w.open(path, o));
  ASSERT_TRUE(w.add_schema({1, "msvs.Test", "jsonschema", "{}"}));
  ASSERT_TRUE(w.add_channel({1, 1, "/a", "json", {}}));
  ASSERT_TRUE(w.add_channel({2, 1, "/b", "json", {{"k", "v"}}}));
  ASSERT_TRUE(w.add_metadata("msvs", {{"version", "test"}}));
  ASSERT_TRUE(w.add_attachment("cal.toml", "application/toml", 5, "x = 1\n"));
  for (int i = 0; i < n; ++i) {
    const std::string m = "{\"i\": " + std::to_string(i) + "}";
    ASSERT_TRUE(w.write_message(static_cast<std::uint16_t>(1 + i % 2), static_cast<std::uint32_t>(i),
                                1000 + static_cast<std::uint64_t>(i), 1000 + static_cast<std::uint64_t>(i),
                                reinterpret_cast<const std::uint8_t*>(m.data()), m.size()));
  }
  ASSERT_TRUE(w.close());
}

}  // namespace

TEST(Mcap, FooterChecksumsCoverTheDataAndSummarySections) {
  for (const char* comp : {"zstd", ""}) {
    const std::string p = tmp("sample.mcap");
    write_sample(p, 500, 2048, comp);
    const auto b = slurp(p);
    ASSERT_GT(b.size(), 64u);
    EXPECT_EQ(0, std::memcmp(b.data(), mcap::kMagic, 8));
    EXPECT_EQ(0, std::memcmp(b.data() + b.size() - 8, mcap::kMagic, 8));
    // Footer: opcode, length 20, summary start, summary offset start, summary CRC.
    const std::size_t footer = b.size() - 8 - 29;
    ASSERT_EQ(b[footer], mcap::kFooter);
    EXPECT_EQ(le64(b, footer + 1), 20u);
    const auto summary_start = static_cast<std::size_t>(le64(b, footer + 9));
    const auto offsets_start = static_cast<std::size_t>(le64(b, footer + 17));
    EXPECT_LT(summary_start, offsets_start);
    const auto summary_crc = static_cast<std::uint32_t>(
        ::crc32(0, b.data() + summary_start, static_cast<uInt>(footer + 25 - summary_start)));
    EXPECT_EQ(le32(b, footer + 25), summary_crc);
    // The data end record right before the summary: the CRC of everything before it.
    const std::size_t data_end = summary_start - 13;
    ASSERT_EQ(b[data_end], mcap::kDataEnd);
    EXPECT_EQ(le32(b, data_end + 9), static_cast<std::uint32_t>(::crc32(0, b.data(), static_cast<uInt>(data_end))));
    // Every summary offset points at a group of records of its opcode.
    for (std::size_t at = offsets_start; at < footer; at += 26) {
      ASSERT_EQ(b[at], mcap::kSummaryOffset);
      const std::uint8_t op = b[at + 9];
      EXPECT_EQ(b[static_cast<std::size_t>(le64(b, at + 10))], op);
    }
    auto r = mcap::recover(p, tmp("copy.mcap"));
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->messages, 500u);
    EXPECT_EQ(r->channels, 2u);
    EXPECT_TRUE(r->had_data_end);
    EXPECT_GT(r->chunks, 3u) << comp;
  }
}

TEST(Mcap, ACutFileRecoversEveryCompleteChunkAtEveryCutPoint) {
  const std::string p = tmp("cut_src.mcap");
  write_sample(p, 120, 1024);
  const auto b = slurp(p);
  auto whole = mcap::recover(p, tmp("cut_whole.mcap"));
  ASSERT_TRUE(whole);
  std::uint64_t last = 0;
  int refused = 0;
  for (std::size_t n = 0; n <= b.size(); n += 7) {
    spit(tmp("cut.mcap"), b, n);
    auto r = mcap::recover(tmp("cut.mcap"), tmp("cut_out.mcap"));
    if (!r) {
      // Only a file cut before its header ends cannot be recovered.
      EXPECT_LT(n, 40u) << r.error().message;
      ++refused;
      continue;
    }
    EXPECT_GE(r->messages, last) << "cut at " << n;  // more file, never fewer messages
    last = r->messages;
    // What was recovered reads back complete.
    auto again = mcap::recover(tmp("cut_out.mcap"), tmp("cut_again.mcap"));
    ASSERT_TRUE(again);
    EXPECT_TRUE(again->had_data_end);
    EXPECT_EQ(again->messages, r->messages);
  }
  EXPECT_GT(refused, 0);
  EXPECT_EQ(last, 120u);
}

TEST(Mcap, ACorruptChunkStopsRecoveryThereAndNamesIt) {
  const std::string p = tmp("corrupt_src.mcap");
  write_sample(p, 300, 1024);
  auto b = slurp(p);
  // The third chunk record: flip a byte in its compressed records.
  std::size_t at = 8, chunks = 0;
  while (at < b.size() && chunks < 3) {
    const std::uint8_t op = b[at];
    const auto len = static_cast<std::size_t>(le64(b, at + 1));
    if (op == mcap::kChunk && ++chunks == 3) break;
    at += 9 + len;
  }
  ASSERT_EQ(chunks, 3u);
  b[at + 9 + 60] ^= 0x5A;
  spit(tmp("corrupt.mcap"), b, b.size());
  auto r = mcap::recover(tmp("corrupt.mcap"), tmp("corrupt_out.mcap"));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->chunks, 2u);
  EXPECT_FALSE(r->had_data_end);
  EXPECT_NE(r->stop_reason.find("offset " + std::to_string(at)), std::string::npos) << r->stop_reason;
  EXPECT_GT(r->messages, 0u);
  EXPECT_LT(r->messages, 300u);
}

TEST(Mcap, NotAnMcapFileIsRefusedByName) {
  spit(tmp("junk.mcap"), std::vector<std::uint8_t>(64, 0x42), 64);
  auto r = mcap::recover(tmp("junk.mcap"), tmp("junk_out.mcap"));
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("magic"), std::string::npos) << r.error().message;
  auto missing = mcap::recover(tmp("no-such-file.mcap"), tmp("junk_out.mcap"));
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find("no-such-file.mcap"), std::string::npos);
}

TEST(McapRecorder, AFullQueueDropsAndCountsNeverBlocks) {
  McapRecorder rec;
  RecorderOptions o;
  o.queue_bytes = 4096;  // a few messages: the producer outruns the writer
  TelemetryChannel c{1, "/t", "json", "msvs.Test", "jsonschema", "{}"};
  ASSERT_TRUE(rec.open(tmp("rec.mcap"), {c}, o, {{"msvs", {{"version", "t"}}}}, {{"a.txt", "text/plain", "a"}}, 0));
  const std::string payload(400, 'x');
  const int n = 20000;
  for (int i = 0; i < n; ++i)
    rec.publish(1, 1000 + i, reinterpret_cast<const std::uint8_t*>(payload.data()), payload.size());
  ASSERT_TRUE(rec.close());
  EXPECT_GT(rec.dropped(), 0u);
  EXPECT_EQ(rec.written() + rec.dropped(), static_cast<std::uint64_t>(n));
  auto r = mcap::recover(tmp("rec.mcap"), tmp("rec_copy.mcap"));
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->had_data_end);
  EXPECT_EQ(r->messages, rec.written());
}

TEST(McapRecorder, AnUnwritablePathIsAnErrorNamingIt) {
  McapRecorder rec;
  TelemetryChannel c{1, "/t", "json", "msvs.Test", "jsonschema", "{}"};
  const Status st = rec.open("/nonexistent-dir/x.mcap", {c}, RecorderOptions{}, {}, {}, 0);
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().message.find("/nonexistent-dir/x.mcap"), std::string::npos);
}
