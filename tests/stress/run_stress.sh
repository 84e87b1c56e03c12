#!/usr/bin/env bash
# run_stress.sh MSVS WORKDIR [SECONDS]: `msvs run` on tests/stress/stress.toml (fusion on every
# core) while stress-ng loads every CPU for SECONDS (default 60). Passes when the base never faulted
# (stale feedback) and no gap between the firmware's 0x111 motion commands in its candump log
# (log.candump) exceeds two periods of the 50 Hz command rate.
set -euo pipefail
msvs=$1 work=$2 secs=${3:-60}
here=$(cd "$(dirname "$0")" && pwd)
command -v stress-ng >/dev/null || { echo "run_stress: stress-ng missing (apt-get install stress-ng; scripts/setup.sh does)" >&2; exit 1; }
mkdir -p "$work"
cpus=$(nproc)
sed -e "s|@CPUS@|$cpus|" -e "s|@CANLOG@|$work/can.log|" "$here/stress.toml" >"$work/stress.toml"
rm -f "$work/can.log" "$work/run.json"
stress-ng --cpu "$cpus" --quiet &
load=$!
trap 'kill $load 2>/dev/null || true' EXIT
sleep 1
# SECONDS of wall time under load, then SIGTERM: the service's normal stop (zero command, exit 0).
"$msvs" run --config "$work/stress.toml" --json "$work/run.json" 2>"$work/run.log" &
fw=$!
sleep "$secs"
kill -TERM $fw 2>/dev/null || true
rc=0
wait $fw || rc=$?
kill $load 2>/dev/null || true
wait $load 2>/dev/null || true
grep -E "threads:|warning" "$work/run.log" || true
tail -1 "$work/run.log"
[ "$rc" = 0 ] || { echo "run_stress: msvs run exited $rc" >&2; tail -20 "$work/run.log" >&2; exit 1; }
cat "$work/run.json"
state=$(sed -n 's/.*"state": "\([A-Z]*\)".*/\1/p' "$work/run.json")
fault=$(sed -n 's/.*"fault": "\([^"]*\)".*/\1/p' "$work/run.json")
# The safety path's own fault is the base's (stale feedback and the like); a fusion stage starved by
# the load may end the run otherwise (divergence: the loop stopped the base itself), which is
# reported: the test is about the CAN thread.
case "$fault" in *base-not-ready*) echo "run_stress: the base faulted under load ($fault)" >&2; exit 1 ;; esac
[ "$fault" = none ] || echo "run_stress: note: the loop ended in $state ($fault) under load"
# Gaps between consecutive 0x111 frames (candump -l time stamps), over the whole run.
awk -v limit_ms=40 '
  / 111#/ { split($1, a, /[()]/); t = a[2] + 0; if (n > 0) { g = (t - p) * 1000; if (g > max) max = g; if (g > limit_ms) over++ } p = t; n++ }
  END {
    printf "run_stress: %d motion commands, largest gap %.2f ms, %d gaps over %d ms\n", n, max, over, limit_ms
    if (n < 100 || over > 0) exit 1
  }' "$work/can.log"
