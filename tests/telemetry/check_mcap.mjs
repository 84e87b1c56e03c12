// node check_mcap.mjs FILE.mcap TELEMETRY.csv
// A complete recording: the indexed reader (summary, indexes, statistics) and the streaming reader
// (file order) agree with each other, with the channel model and with the CSV.
import { readFileSync } from "node:fs";
import { CHANNELS, check, checkImage, checkMagic, compareWithCsv, fail, indexedReader, json, readCsv, streamRecords } from "./mcap_lib.mjs";

const [file, csv] = process.argv.slice(2);
const buf = new Uint8Array(readFileSync(file));
checkMagic(buf, true);
const reader = await indexedReader(buf);
check(reader.header.library.startsWith("msvs"), `header library "${reader.header.library}"`);
const topics = new Map([...reader.channelsById.values()].map((c) => [c.topic, c]));
for (const [topic, schemaName] of Object.entries(CHANNELS)) {
  const c = topics.get(topic);
  if (!c) fail(`channel ${topic} missing`);
  const s = reader.schemasById.get(c.schemaId);
  if (!s || s.name !== schemaName) fail(`${topic}: schema ${s?.name}, expected ${schemaName}`);
  if (c.messageEncoding !== "json" || s.encoding !== "jsonschema") fail(`${topic}: encodings ${c.messageEncoding}/${s.encoding}`);
  JSON.parse(new TextDecoder().decode(s.data));
}
check(topics.size === Object.keys(CHANNELS).length, `${topics.size} channels with Foxglove / msvs schema names`);
check(reader.chunkIndexes.length > 0 && reader.chunkIndexes.every((c) => c.compression === "zstd"), `${reader.chunkIndexes.length} zstd chunks`);

// Messages through the indexes (log-time order), counted per channel.
const counts = new Map();
const telemetry = [];
let images = 0, logs = 0, minT = null, maxT = null;
for await (const m of reader.readMessages()) {
  counts.set(m.channelId, (counts.get(m.channelId) ?? 0n) + 1n);
  minT = minT === null || m.logTime < minT ? m.logTime : minT;
  maxT = maxT === null || m.logTime > maxT ? m.logTime : maxT;
  const topic = reader.channelsById.get(m.channelId).topic;
  const j = json(m.data);
  if (topic === "/msvs/telemetry") telemetry.push(j);
  if (topic.endsWith("image") || topic === "/msvs/reference") {
    checkImage(j, topic);
    images++;
  }
  if (topic === "/msvs/log") logs++;
}
const st = reader.statistics;
check(st !== undefined, "statistics record present");
const total = [...counts.values()].reduce((a, b) => a + b, 0n);
check(st.messageCount === total, `statistics: ${st.messageCount} messages = ${total} read`);
for (const [ch, n] of counts) if (st.channelMessageCounts.get(ch) !== n) fail(`statistics: channel ${ch} count`);
check(st.messageStartTime === minT && st.messageEndTime === maxT, "statistics: message start and end times");
check(st.channelCount === topics.size && st.chunkCount === reader.chunkIndexes.length, "statistics: channel and chunk counts");
check(images > 0 && logs > 0, `${images} images (data = step x height bytes), ${logs} log messages`);

// File order through the streaming reader: the same messages, log times never decrease.
const { records, done } = streamRecords(buf);
check(done, "streaming reader reached the end of the file");
const msgs = records.filter((r) => r.type === "Message");
check(BigInt(msgs.length) === total, `streaming reader: ${msgs.length} messages`);
let ordered = 0;
for (let i = 1; i < msgs.length; i++) {
  if (msgs[i].logTime < msgs[i - 1].logTime) fail(`log time decreases at message ${i}`);
  ++ordered;
}
check(msgs.length > 1 && ordered === msgs.length - 1, `log times never decrease in file order (${ordered} pairs)`);

// Metadata and the calibration attachment.
const meta = [];
for await (const m of reader.readMetadata()) meta.push(m);
const msvsMeta = meta.find((m) => m.name === "msvs");
check(msvsMeta?.metadata.get("version")?.length > 0, `metadata msvs.version = ${msvsMeta?.metadata.get("version")}`);
check(meta.find((m) => m.name === "config")?.metadata.get("toml")?.includes("[loop]"), "metadata config (resolved TOML)");
const att = [];
for await (const a of reader.readAttachments()) att.push(a);
check(att.some((a) => a.name === "camera_calibration.toml" && a.data.length > 100), "camera calibration attachment");

// The same rows as the CSV.
const rows = readCsv(csv);
check(Math.abs(telemetry.length - rows.length) <= 1, `telemetry messages ${telemetry.length} = CSV rows ${rows.length} (+/- 1)`);
const compared = compareWithCsv(telemetry, rows);
check(compared >= rows.length - 1, `${compared} telemetry messages equal their CSV rows`);

// The bridge link's counters (run_mcap.sh sends one malformed message on bridge.socket).
let bridge = null, bridgeMsgs = 0;
for await (const m of reader.readMessages({ topics: ["/msvs/bridge"] })) {
  bridge = json(m.data);
  bridgeMsgs++;
}
check(bridgeMsgs >= 3, `${bridgeMsgs} /msvs/bridge status messages`);
check(bridge.connections >= 1 && bridge.malformed >= 1 && bridge.connected === false && bridge.teleop.active === false,
  `/msvs/bridge counts the garbage: connections ${bridge?.connections}, malformed ${bridge?.malformed} (${bridge?.last_error})`);

// The layout in docs/foxglove: every topic it shows is recorded, every plotted field is present.
const layout = JSON.parse(readFileSync(new URL("../../docs/foxglove/msvs-layout.json", import.meta.url), "utf8"));
const sample = { "/msvs/telemetry": telemetry.at(-1) };
for await (const m of reader.readMessages({ topics: ["/msvs/base"] })) sample["/msvs/base"] = json(m.data);
let refs = 0;
for (const [id, cfg] of Object.entries(layout.configById)) {
  const topics = [cfg.imageMode?.imageTopic, cfg.topicToRender, cfg.topicPath].filter(Boolean);
  for (const t of topics) if (!CHANNELS[t]) fail(`layout ${id}: topic ${t} is not a channel`);
  for (const p of cfg.paths ?? []) {
    const [topic, ...field] = p.value.split(".");
    let v = sample[topic];
    for (const f of field) v = v?.[f];
    if (v === undefined) fail(`layout ${id}: ${p.value} is not in the recorded messages`);
    refs++;
  }
  refs += topics.length;
}
check(refs > 10, `docs/foxglove/msvs-layout.json: ${refs} topics and fields, all recorded`);
