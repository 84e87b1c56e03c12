#!/usr/bin/env bash
# MCAP recording of `msvs run` on firmware/config/sim.toml, read by the official TypeScript reader.
#   run_mcap.sh MSVS SIM_TOML WORKDIR term   5 s, then SIGTERM: a complete file (check_mcap.mjs)
#   run_mcap.sh MSVS SIM_TOML WORKDIR kill   5 s, then SIGKILL: a cut file, streamed and recovered
set -euo pipefail
msvs=$1 sim=$2 work=$3 mode=$4
here=$(cd "$(dirname "$0")" && pwd)
command -v node >/dev/null || { echo "FAIL: node not found (scripts/setup.sh installs it)"; exit 1; }
[ -d "$here/node_modules/@mcap/core" ] || { echo "FAIL: $here/node_modules missing (scripts/setup.sh runs npm ci)"; exit 1; }
rm -rf "$work" && mkdir -p "$work"
# The desk simulation as shipped, with the CSV beside the recording.
# The ROS 2 bridge's link too: a client sends one malformed message, which /msvs/bridge must count.
{ cat "$sim"; printf '\n[log]\ntelemetry_csv = "%s/telemetry.csv"\n' "$work"
  printf '\n[bridge]\nsocket = "%s/bridge.sock"\n' "$work"; } >"$work/run.toml"
"$msvs" run --config "$work/run.toml" --record "$work/run.mcap" --json "$work/run.json" >"$work/msvs.log" 2>&1 &
pid=$!
/usr/bin/python3 - "$work/bridge.sock" <<'PY'
import socket, sys, time
for _ in range(100):  # msvs binds the socket once its graph is up
    try:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        s.connect(sys.argv[1])
        break
    except OSError:
        time.sleep(0.05)
else:
    sys.exit("FAIL: no bridge socket")
s.send(b"garbage, not MSVB")
s.settimeout(2)
try:
    s.recv(64)  # msvs hangs up on it
except OSError:
    pass
PY
sleep 5
if [ "$mode" = kill ]; then
  kill -KILL $pid
  wait $pid 2>/dev/null || true
  echo "killed msvs after 5 s: $(stat -c %s "$work/run.mcap") bytes recorded"
  "$msvs" mcap recover "$work/run.mcap" "$work/recovered.mcap"
  node "$here/check_mcap_cut.mjs" "$work/run.mcap" "$work/recovered.mcap" "$work/telemetry.csv"
else
  kill -TERM $pid
  rc=0
  wait $pid || rc=$?
  # Stopped by the signal before CONVERGED (loop.exit_on_converged): exit 1, the contract's, and the
  # JSON says so; converged within the 5 s: exit 0. Anything else (a fault, a missing JSON) fails.
  /usr/bin/python3 "$here/run_accepted.py" "$work/run.json" "$rc" || { cat "$work/msvs.log"; exit 1; }
  node "$here/check_mcap.mjs" "$work/run.mcap" "$work/telemetry.csv"
fi
echo "PASS"
