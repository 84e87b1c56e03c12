// node check_sim.mjs RUN.mcap RUN.csv
// msvs sim --record: one telemetry message per iteration with the CSV's error and twist, the fused
// image of each iteration, the reference once, the camera's ground-truth pose on /msvs/odom.
import { readFileSync } from "node:fs";
import { check, checkImage, checkMagic, fail, indexedReader, json, readCsv } from "./mcap_lib.mjs";

const [file, csv] = process.argv.slice(2);
const buf = new Uint8Array(readFileSync(file));
checkMagic(buf, true);
const reader = await indexedReader(buf);
const rows = readCsv(csv);
const got = { telemetry: [], fused: 0, reference: 0, odom: [] };
for await (const m of reader.readMessages()) {
  const topic = reader.channelsById.get(m.channelId).topic;
  const j = json(m.data);
  if (topic === "/msvs/telemetry") got.telemetry.push(j);
  if (topic === "/msvs/fused_image") got.fused += checkImage(j, topic).length > 0;
  if (topic === "/msvs/reference") got.reference += checkImage(j, topic).length > 0;
  if (topic === "/msvs/odom") got.odom.push(j);
}
check(rows.length > 0 && got.telemetry.length === rows.length,
  `${got.telemetry.length} telemetry messages = ${rows.length} CSV iterations`);
// A CSV value that is missing or not a finite number fails: a comparison with NaN is always false,
// so it would pass a difference test silently.
const num = (r, key) => {
  const v = Number(r[key]);
  if (r[key] === undefined || r[key] === "" || !Number.isFinite(v)) fail(`iteration ${r.iteration}: CSV ${key} is '${r[key]}'`);
  return v;
};
const finite = (v, what) => {
  if (typeof v !== "number" || !Number.isFinite(v)) fail(`${what} is ${JSON.stringify(v)}, not a finite number`);
  return v;
};
let compared = 0;
check(got.fused === rows.length && got.reference === 1, `${got.fused} fused images, ${got.reference} reference`);
for (const [i, t] of got.telemetry.entries()) {
  const r = rows[i];
  const rmse = num(r, "rmse");
  if (t.iteration !== num(r, "iteration") || !(Math.abs(finite(t.photometric_error, "photometric_error") - rmse) <= 1e-8 * (1 + rmse)))
    fail(`iteration ${r.iteration}: error ${t.photometric_error} vs CSV ${r.rmse}`);
  if (!(Math.abs(finite(t.commanded?.v, "commanded.v") - num(r, "vz")) <= 1e-8) ||
      !(Math.abs(finite(t.commanded?.w, "commanded.w") - num(r, "wz")) <= 1e-8))
    fail(`iteration ${r.iteration}: twist vs CSV`);
  if (typeof t.phase !== "string" || t.phase !== r.phase) fail(`iteration ${r.iteration}: phase ${t.phase} vs CSV ${r.phase}`);
  ++compared;
}
check(compared === rows.length, `every iteration's error, twist and phase equal the CSV's (${compared} compared)`);
const last = got.odom.at(-1), lr = rows.at(-1);
check(got.odom.length === rows.length && last.frame_id === "desired_camera", "the camera pose in the desired camera's frame");
const p = last.pose.position;
check(Math.abs(finite(p.x, "pose x") - num(lr, "tx_m")) < 1e-8 && Math.abs(finite(p.z, "pose z") - num(lr, "tz_m")) < 1e-8,
  "the final pose equals the CSV's");
console.log("PASS");
