// Reads an msvs recording with the official MCAP TypeScript reader (@mcap/core) and checks it
// against the channel model (docs/telemetry.md) and the run's telemetry CSV.
import { readFileSync } from "node:fs";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import zstd from "@foxglove/wasm-zstd";

await zstd.isLoaded;
export const decompressHandlers = {
  zstd: (buffer, size) => new Uint8Array(zstd.decompress(buffer, Number(size))),
};

// The channel model: topic -> schema name (Foxglove's names where Foxglove has the type).
export const CHANNELS = {
  "/msvs/fused_image": "foxglove.RawImage",
  "/msvs/reference": "foxglove.RawImage",
  "/msvs/telemetry": "msvs.Telemetry",
  "/msvs/base": "msvs.BaseStatus",
  "/msvs/camera": "msvs.CameraStatus",
  "/msvs/odom": "foxglove.PoseInFrame",
  "/msvs/log": "foxglove.Log",
  "/msvs/bridge": "msvs.BridgeStatus",
};

export function fail(msg) {
  console.error(`FAIL: ${msg}`);
  process.exit(1);
}
export function check(cond, msg) {
  if (!cond) fail(msg);
  console.log(`ok: ${msg}`);
}

const MAGIC = [0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a];
export function checkMagic(buf, tail) {
  check(MAGIC.every((b, i) => buf[i] === b), "leading magic");
  if (tail) check(MAGIC.every((b, i) => buf[buf.length - 8 + i] === b), "trailing magic");
}

export async function indexedReader(buf) {
  const readable = {
    size: async () => BigInt(buf.length),
    read: async (offset, size) => buf.subarray(Number(offset), Number(offset + size)),
  };
  return McapIndexedReader.Initialize({ readable, decompressHandlers });
}

// Every record in file order, as a streaming reader sees it (a cut file ends without error).
export function streamRecords(buf) {
  const r = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  r.append(buf);
  const out = [];
  for (let rec; (rec = r.nextRecord()) !== undefined; ) out.push(rec);
  return { records: out, done: r.done() };
}

export function readCsv(path) {
  // A row without its newline was cut by the kill (the CSV is stdio-buffered): not a row.
  const lines = readFileSync(path, "utf8").split("\n");
  lines.pop();
  const head = lines[0].split(",");
  return lines.slice(1).map((l) => Object.fromEntries(l.split(",").map((v, i) => [head[i], v])));
}

const dec = new TextDecoder();
export const json = (data) => JSON.parse(dec.decode(data));

export function checkImage(m, topic) {
  const expectEnc = topic === "/msvs/fused_image" ? "mono8" : "32FC1";
  const bpp = expectEnc === "mono8" ? 1 : 4;
  if (m.encoding !== expectEnc) fail(`${topic}: encoding ${m.encoding}, expected ${expectEnc}`);
  if (m.step !== m.width * bpp) fail(`${topic}: step ${m.step} != width ${m.width} x ${bpp}`);
  const bytes = Buffer.from(m.data, "base64");
  if (bytes.length !== m.step * m.height) fail(`${topic}: ${bytes.length} bytes of data, step x height = ${m.step * m.height}`);
  if (expectEnc === "32FC1") {
    const f = new Float32Array(bytes.buffer, bytes.byteOffset, bytes.length / 4);
    if (!f.every(Number.isFinite)) fail(`${topic}: non-finite pixels`);
  }
  return bytes;
}

// Telemetry messages against CSV rows of the same cycle (the CSV prints 6 decimals; rmse and the
// twist 5 or 6): same state, iteration and values.
export function compareWithCsv(telemetry, rows) {
  const byCycle = new Map(rows.map((r) => [Number(r.cycle), r]));
  let compared = 0;
  for (const t of telemetry) {
    const r = byCycle.get(t.cycle);
    if (r === undefined) continue;
    const near = (a, b, tol) => Math.abs(a - Number(b)) <= tol;
    if (t.state !== r.state) fail(`cycle ${t.cycle}: state ${t.state} vs CSV ${r.state}`);
    if (t.iteration !== Number(r.iteration)) fail(`cycle ${t.cycle}: iteration ${t.iteration} vs CSV ${r.iteration}`);
    if (!near(t.photometric_error, r.rmse, 1e-6)) fail(`cycle ${t.cycle}: error ${t.photometric_error} vs CSV ${r.rmse}`);
    if (!near(t.commanded.v, r.v, 1e-5) || !near(t.commanded.w, r.w, 1e-5))
      fail(`cycle ${t.cycle}: command (${t.commanded.v}, ${t.commanded.w}) vs CSV (${r.v}, ${r.w})`);
    if (!near(t.goal.x, r.goal_x_m, 1e-6) || !near(t.goal.yaw, r.goal_yaw_rad, 1e-6))
      fail(`cycle ${t.cycle}: goal vs CSV`);
    if (!near(t.gain, r.boost, 1e-3)) fail(`cycle ${t.cycle}: gain ${t.gain} vs CSV ${r.boost}`);
    if (!near(t.stages_ms.fusion, r.fusion_ms, 1e-3)) fail(`cycle ${t.cycle}: fusion ms vs CSV`);
    if (Math.abs(t.timestamp.sec + t.timestamp.nsec * 1e-9) < 1e9) fail(`cycle ${t.cycle}: timestamp is not Unix time`);
    compared++;
  }
  return compared;
}
