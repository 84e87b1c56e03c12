// node check_mcap_cut.mjs CUT.mcap RECOVERED.mcap TELEMETRY.csv
// A recording cut by SIGKILL: the streaming reader recovers the messages of every complete chunk
// without error, and the file msvs mcap recover wrote is complete (indexed reader) with the same.
import { readFileSync } from "node:fs";
import { CHANNELS, check, checkImage, checkMagic, compareWithCsv, fail, indexedReader, json, readCsv, streamRecords } from "./mcap_lib.mjs";

const [cut, recovered, csv] = process.argv.slice(2);
const cbuf = new Uint8Array(readFileSync(cut));
checkMagic(cbuf, false);
let cutStream;
try {
  cutStream = streamRecords(cbuf);
} catch (e) {
  fail(`streaming reader on the cut file: ${e.message}`);
}
check(!cutStream.done, "the cut file has no footer (the process was killed)");
const channels = new Map(cutStream.records.filter((r) => r.type === "Channel").map((c) => [c.id, c.topic]));
check(channels.size === Object.keys(CHANNELS).length, `streaming reader: the ${channels.size} channels`);
const cutMsgs = cutStream.records.filter((r) => r.type === "Message");
check(cutMsgs.length > 0, `streaming reader recovers ${cutMsgs.length} messages from the cut file`);

const rbuf = new Uint8Array(readFileSync(recovered));
checkMagic(rbuf, true);
const reader = await indexedReader(rbuf);
const telemetry = [];
let n = 0;
for await (const m of reader.readMessages()) {
  n++;
  const topic = reader.channelsById.get(m.channelId).topic;
  const j = json(m.data);
  if (topic === "/msvs/telemetry") telemetry.push(j);
  if (topic === "/msvs/fused_image" || topic === "/msvs/reference") checkImage(j, topic);
}
check(n === cutMsgs.length, `recovered file: ${n} messages = the streaming reader's ${cutMsgs.length}`);
check(reader.statistics.messageCount === BigInt(n), "recovered file: statistics match");
const cycles = telemetry.map((t) => t.cycle);
check(cycles.every((c, i) => i === 0 || c === cycles[i - 1] + 1), `recovered telemetry: cycles ${cycles[0]}..${cycles.at(-1)} without a gap`);
// The CSV (stdio-buffered, also cut by the kill) and the recording agree where both have the cycle.
const compared = compareWithCsv(telemetry, readCsv(csv));
check(compared > 0, `${compared} recovered telemetry messages equal their CSV rows`);
