// node check_live.mjs MSVS SIM_TOML WORKDIR
// The Foxglove WebSocket live view of `msvs run` on firmware/config/sim.toml, through Foxglove's own
// client (@foxglove/ws-protocol over ws): serverInfo and the advertised channels, the telemetry rate,
// decodable images, unsubscribe, and a client that stops reading (dropped at the server, the loop
// and the other client unaffected).
import { spawn } from "node:child_process";
import { mkdirSync, readFileSync, rmSync, writeFileSync } from "node:fs";
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
import { CHANNELS, check, checkImage, fail } from "./mcap_lib.mjs";

const [msvs, sim, work] = process.argv.slice(2);
rmSync(work, { recursive: true, force: true });
mkdirSync(work, { recursive: true });
// Full-size images and a small client queue, so a stalled client fills it within seconds.
writeFileSync(`${work}/run.toml`, readFileSync(sim, "utf8") +
  '\n[telemetry]\nws = "127.0.0.1:0"\nimage_decimate = 1\nws_client_queue_kb = 64\n');
const rateHz = Number(/rate_hz\s*=\s*([0-9.]+)/.exec(readFileSync(sim, "utf8"))[1]);
const proc = spawn(msvs, ["run", "--config", `${work}/run.toml`, "--json", `${work}/run.json`], { stdio: ["ignore", "ignore", "pipe"] });
let stderr = "";
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const port = await new Promise((resolve, reject) => {
  proc.stderr.on("data", (d) => {
    stderr += d;
    const m = /live view on ws:\/\/127\.0\.0\.1:(\d+)/.exec(stderr);
    if (m) resolve(Number(m[1]));
  });
  proc.on("exit", (c) => reject(new Error(`msvs exited ${c}:\n${stderr}`)));
  setTimeout(() => reject(new Error(`no live view announced:\n${stderr}`)), 30000);
}).catch((e) => fail(e.message));
const exited = new Promise((r) => proc.on("exit", (code) => r(code)));

function connect() {
  const ws = new WebSocket(`ws://127.0.0.1:${port}`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  const client = new FoxgloveClient({ ws });
  const state = { ws, client, info: null, channels: [], got: new Map(), images: 0 };
  client.on("serverInfo", (i) => (state.info = i));
  client.on("advertise", (c) => state.channels.push(...c));
  client.on("error", (e) => fail(`client error: ${e.message}`));
  client.on("message", ({ subscriptionId, data }) => {
    state.got.set(subscriptionId, (state.got.get(subscriptionId) ?? 0) + 1);
    const sub = state.subs?.get(subscriptionId);
    if (sub?.topic === "/msvs/fused_image" || sub?.topic === "/msvs/reference") {
      checkImage(JSON.parse(new TextDecoder().decode(data)), sub.topic);
      state.images++;
    }
  });
  return state;
}
const until = async (cond, ms, what) => {
  for (let t = 0; !cond(); t += 20) {
    if (t > ms) fail(`timed out waiting for ${what}`);
    await sleep(20);
  }
};

const a = connect();
await until(() => a.info && a.channels.length >= 7, 10000, "serverInfo and advertise");
check(a.info.name.startsWith("msvs"), `serverInfo from "${a.info.name}", capabilities [${a.info.capabilities}]`);
let advertised = 0;
for (const [topic, schemaName] of Object.entries(CHANNELS)) {
  const c = a.channels.find((x) => x.topic === topic);
  if (!c || c.schemaName !== schemaName || c.encoding !== "json") fail(`advertised ${topic}: ${JSON.stringify(c?.schemaName)}`);
  ++advertised;
}
check(advertised > 0 && advertised === Object.keys(CHANNELS).length, `the ${advertised} channels advertised with their schema names`);
const byTopic = (s, t) => s.channels.find((c) => c.topic === t).id;
const subscribe = (s, topics) => {
  s.subs = new Map();
  for (const t of topics) s.subs.set(s.client.subscribe(byTopic(s, t)), { topic: t });
};
subscribe(a, ["/msvs/telemetry", "/msvs/fused_image", "/msvs/reference", "/msvs/log", "/msvs/odom", "/msvs/base"]);
const subOf = (s, t) => [...s.subs].find(([, v]) => v.topic === t)[0];
// Servoing starts after the reference capture: wait for the first fused image, then count 3 s.
await until(() => (a.got.get(subOf(a, "/msvs/fused_image")) ?? 0) > 0, 20000, "the first fused image");
const t0 = a.got.get(subOf(a, "/msvs/telemetry")) ?? 0;
await sleep(3000);
const n3 = (a.got.get(subOf(a, "/msvs/telemetry")) ?? 0) - t0;
check(n3 >= 0.9 * 3 * rateHz, `${n3} telemetry messages in 3 s (loop at ${rateHz} Hz, at least 90 %)`);
check(a.images > 3, `${a.images} images decoded (data = step x height bytes)`);

// Unsubscribe: after in-flight frames, nothing more on that subscription.
const tel = subOf(a, "/msvs/telemetry");
a.client.unsubscribe(tel);
await sleep(300);
const after = a.got.get(tel);
await sleep(1000);
check(a.got.get(tel) === after, "no telemetry after unsubscribing (1 s)");

// A client that subscribes to everything and stops reading.
const b = connect();
await until(() => b.info && b.channels.length >= 7, 10000, "the second client's advertise");
subscribe(b, Object.keys(CHANNELS));
// The reference was captured long before: it is latched for late subscribers.
await until(() => (b.got.get(subOf(b, "/msvs/reference")) ?? 0) >= 1, 5000, "the latched reference");
check((b.got.get(subOf(b, "/msvs/reference")) ?? 0) >= 1, "a late subscriber received the latched reference");
b.ws._socket.pause();
const imgA = subOf(a, "/msvs/fused_image");
const a0 = a.got.get(imgA);
await sleep(6000);
const aImages = a.got.get(imgA) - a0;
check(aImages >= 0.9 * 6 * rateHz * 0.9, `the reading client kept receiving while the other stalled: ${aImages} images in 6 s`);
proc.kill("SIGTERM");
const code = await exited;
if (code > 1) fail(`msvs exited ${code}:\n${stderr}`);
const sum = JSON.parse(readFileSync(`${work}/run.json`, "utf8"));
check(sum.telemetry.live_dropped > 0, `the stalled client's messages were dropped at the server (${sum.telemetry.live_dropped})`);
// A client that stalls must not hold the loop: a loop blocked on its socket for the 6 s stall would
// slip on most of its ~60 cycles. A cycle or two lost to the scheduler on a loaded machine (CI runs
// this beside other tests) is not that, so the bound is 5 % of the cycles, not zero.
const lost = sum.slips + sum.overruns.cycle;
check(lost <= 0.05 * sum.cycles, `loop: ${sum.cycles} cycles, ${sum.slips} slips, ${sum.overruns.cycle} cycle overruns (at most 5 %)`);
a.ws.close();
b.ws.terminate();
console.log("PASS");
process.exit(0);
