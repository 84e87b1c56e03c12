// node tests/telemetry/measure_overhead.mjs MSVS [RATE_HZ...]
// The loop's slips, overruns and mean cycle time on firmware/config/sim.toml with telemetry off, and
// with the recorder and the live view on (a reading client subscribed to every channel and a client
// that stops reading). A measurement, not a test: it prints one line per run.
import { spawn } from "node:child_process";
import { readFileSync, writeFileSync, mkdtempSync } from "node:fs";
import { tmpdir } from "node:os";
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const [msvs, ...rates] = process.argv.slice(2);
const sim = readFileSync(new URL("../../firmware/config/sim.toml", import.meta.url), "utf8");
const dir = mkdtempSync(`${tmpdir()}/msvs-overhead-`);

function run(conf, json, clients) {
  return new Promise((resolve) => {
    const p = spawn(msvs, ["run", "--config", conf, "--json", json], { stdio: ["ignore", "ignore", "pipe"] });
    let err = "", started = false;
    p.stderr.on("data", (d) => {
      err += d;
      const m = /live view on ws:\/\/127\.0\.0\.1:(\d+)/.exec(err);
      if (!m || !clients || started) return;
      started = true;
      for (const stall of [false, true]) {
        const ws = new WebSocket(`ws://127.0.0.1:${m[1]}`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
        const c = new FoxgloveClient({ ws });
        c.on("error", () => {});
        c.on("advertise", (chs) => {
          for (const ch of chs) c.subscribe(ch.id);
          if (stall) setTimeout(() => ws._socket.pause(), 500);
        });
      }
    });
    p.on("exit", () => resolve(JSON.parse(readFileSync(json, "utf8"))));
  });
}

for (const hz of rates.length ? rates.map(Number) : [10, 50]) {
  for (const on of [false, true]) {
    let conf = sim.replace(/^rate_hz = .*$/m, `rate_hz = ${hz}`).replace(/^frame_rate_hz = .*$/m, `frame_rate_hz = ${2 * hz}`);
    if (on) conf += `\n[telemetry]\nrecord = "${dir}/run.mcap"\nws = "127.0.0.1:0"\nimage_decimate = 1\n`;
    writeFileSync(`${dir}/run.toml`, conf);
    const s = await run(`${dir}/run.toml`, `${dir}/run.json`, on);
    const o = s.overruns;
    console.log(`${hz} Hz, telemetry ${on ? "on " : "off"}: ${s.state} after ${s.cycles} cycles, ${s.slips} slips, ` +
      `overruns fusion ${o.fusion} servo ${o.servo} cycle ${o.cycle}, cycle mean ${s.stages_ms_mean.cycle.toFixed(3)} ms` +
      (on ? `, ${s.telemetry.recorded} recorded, ${s.telemetry.record_dropped} record drops, ${s.telemetry.live_dropped} live drops` : ""));
  }
}
process.exit(0);
