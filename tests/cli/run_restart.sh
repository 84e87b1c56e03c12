#!/usr/bin/env bash
# run_restart.sh MSVS WORKDIR: the reference kept across restarts, end to end on the desk's simulated
# hardware. Run 1 captures the reference at the goal (reference.path) and servos; run 2 starts from
# elsewhere with no capture, loads the file, and servos to the same goal on the console's `start`;
# run 3 finds the file damaged, refuses it by name and stays without a reference.
set -euo pipefail
msvs=$1 work=$2
field="/usr/bin/python3 $(cd "$(dirname "$0")/.." && pwd)/lib/json_field.py"
mkdir -p "$work"
ref="$work/reference.msvsref"
rm -f "$ref"
cfg() {  # cfg AUTOSTART [MAX_CYCLES] -> config text
  cat <<TOML
[loop]
rate_hz = 20
autostart = $1
exit_on_converged = true
max_cycles = ${2:-2000}
reference_frames = 1
[camera]
size = 96
frame_rate_hz = 40
[world]
start_x_m = -0.3
start_y_m = 0.05
start_yaw_deg = 5
[fusion]
method = "pca"
[servo]
plane_distance_m = 1.1  # an estimate, 10 % off the simulated wall's 1 m
[reference]
path = "$ref"
[safety]
# The simulated camera renders on a worker beside whatever else the test machine runs (under ASan,
# ten times slower); its freshness is not what this test is about (tests/component covers it).
frame_stale_ms = 5000
[console]
device = "stdio"
TOML
}
cfg true >"$work/run1.toml"
cfg false >"$work/run2.toml"
cfg false 60 >"$work/run3.toml"
fail() { echo "run_restart: $*" >&2; exit 1; }

# The operator types on the console (stdio) through a pipe held open until the run ends.
operate() {  # operate CONFIG LOG JSON -> exit code of msvs run; types "start" once it is up
  local fifo="$work/console.fifo" rc=0
  rm -f "$fifo" && mkfifo "$fifo"
  "$msvs" run --config "$1" --json "$3" <"$fifo" 2>"$2" >/dev/null &
  local pid=$!
  exec 3>"$fifo"
  sleep 2
  echo start >&3
  wait $pid || rc=$?
  exec 3>&-
  return $rc
}
"$msvs" run --config "$work/run1.toml" </dev/null 2>"$work/run1.log" >/dev/null || fail "run 1 did not converge: $(tail -3 "$work/run1.log")"
grep -q "reference saved to $ref" "$work/run1.log" || fail "run 1 saved no reference"
[ -s "$ref" ] || fail "no reference file"

# Run 2: the operator's `start`, after the service is up.
operate "$work/run2.toml" "$work/run2.log" "$work/run2.json" || fail "run 2 did not converge: $(tail -3 "$work/run2.log")"
grep -q "reference loaded from $ref" "$work/run2.log" || fail "run 2 did not load the reference"
grep -q "reference captured" "$work/run2.log" && fail "run 2 captured a new reference"
# The truth must be there and finite (json_field.py fails on a missing or null value), in both.
t=$($field "$work/run2.json" truth_translation_error_m) || fail "run 2: no truth translation"
r=$($field "$work/run2.json" truth_rotation_error_deg) || fail "run 2: no truth rotation"
awk -v t="$t" -v r="$r" 'BEGIN { exit !(t < 0.01 && r < 1) }' || fail "run 2 ended $t m and $r deg from the goal"
echo "run_restart: run 2 servoed to the saved goal, $(awk -v t="$t" -v r="$r" 'BEGIN { printf "%.2f mm %.3f deg", 1000 * t, r }') of truth"

# Run 3: one flipped byte.
python3 -c "import sys; b=bytearray(open(sys.argv[1],'rb').read()); b[len(b)//2]^=0x10; open(sys.argv[1],'wb').write(b)" "$ref"
rc=0
operate "$work/run3.toml" "$work/run3.log" "$work/run3.json" || rc=$?
grep -q "reference '$ref': CRC mismatch (truncated or damaged); no reference until 'ref capture'" "$work/run3.log" ||
  fail "run 3 did not refuse the damaged file by name: $(grep reference "$work/run3.log" | head -3)"
[ "$rc" = 1 ] || fail "run 3 exited $rc (expected 1: never converged)"
grep -q "state IDLE -> SERVOING" "$work/run3.log" && fail "run 3 servoed without a reference"
echo "run_restart: damaged reference refused, the service stayed IDLE"
