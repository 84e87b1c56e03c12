#!/bin/busybox sh
# stress_vm.sh SECONDS (inside the HIL VM): the emulated SCOUT MINI on vcan0 (its bus loop SCHED_FIFO
# above the firmware, as the base's own controller would be), msvs run on hil-stress.toml (fusion on
# every CPU), candump -L on vcan0. Once the reference is captured the base is carried 0.3 m back and
# stress-ng loads every CPU for SECONDS while the loop servos. Passes when the base never faulted
# (stale feedback) and no gap between the firmware's 0x111 commands in candump's time stamps exceeds
# 40 ms (two periods of the 50 Hz rate).
secs=${1:-60}
cd /tmp || exit 1
mkfifo /tmp/emu.in
/bin/msvs-scout-emu --iface vcan0 --world /bin/hil-stress.toml --rt-priority 20 </tmp/emu.in >/tmp/logs/emu.out 2>&1 &
emu=$!
exec 3>/tmp/emu.in
n=0
until grep -q ready /tmp/logs/emu.out 2>/dev/null; do sleep 1; n=$((n + 1)); [ $n -lt 120 ] || { echo "STRESS: emulator not ready"; exit 1; }; done
candump -L vcan0 >/tmp/logs/stress-candump.log &
dump=$!
/bin/msvs run --config /bin/hil-stress.toml --json /tmp/stress.json 2>/tmp/logs/stress-msvs.log &
fw=$!
# The reference first (autostart), at the goal; then the base is carried back and the load starts.
n=0
until grep -q "reference ready" /tmp/logs/stress-msvs.log 2>/dev/null; do
  sleep 1
  n=$((n + 1))
  [ $n -lt 120 ] || { echo "STRESS: no reference after 120 s"; kill -TERM $fw; exit 1; }
done
echo "teleport -0.3 0 0" >&3
stress-ng --cpu "$(nproc)" --quiet &
load=$!
sleep "$secs"
kill -TERM $fw
wait $fw
rc=$?
kill $load $dump
echo quit >&3
wait $emu
grep -E "threads:|warning|FAULT|->" /tmp/logs/stress-msvs.log | head -20
tail -1 /tmp/logs/stress-msvs.log
cat /tmp/stress.json
[ "$rc" = 0 ] || { echo "STRESS: msvs exited $rc"; exit 1; }
# The safety path's own faults: the base's feedback went stale (or any base fault). A fusion stage
# starved by the load may end the run otherwise (e.g. divergence: the loop stopped the base itself),
# which is reported, not failed: the test is about the CAN thread.
grep -q 'base-not-ready' /tmp/stress.json && { echo "STRESS: the base's feedback went stale under load"; exit 1; }
grep -q '"fault": "none"' /tmp/stress.json || echo "STRESS: note: the loop faulted under load: $(sed -n 's/.*"fault": "\([^"]*\)".*/\1/p' /tmp/stress.json)"
awk -v limit_ms=40 '
  / 111#/ { split($1, a, /[()]/); t = a[2] + 0; if (n > 0) { g = (t - p) * 1000; if (g > max) max = g; if (g > limit_ms) over++ } p = t; n++ }
  END {
    printf "STRESS: %d motion commands in candump, largest gap %.2f ms, %d gaps over %d ms\n", n, max, over, limit_ms
    if (n < 100 || over > 0) exit 1
  }' /tmp/logs/stress-candump.log
