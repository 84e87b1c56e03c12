#!/usr/bin/env bash
# aravis_bridge.sh BRIDGE CHECK: Aravis' simulated GigE Vision camera on loopback -> msvs-aravis-bridge
# -> shared-memory ring -> the firmware's camera path (shm_camera_check, static).
set -uo pipefail
bridge=$1 check=$2
ring=/msvs-test-$$
command -v arv-fake-gv-camera-0.8 >/dev/null || { echo "aravis-tools missing (scripts/setup.sh installs it)"; exit 1; }
arv-fake-gv-camera-0.8 -i 127.0.0.1 >/tmp/msvs-fake-cam-$$.log 2>&1 &
fake=$!
sleep 1
"$bridge" --camera 127.0.0.1 --ring "$ring" --fps 20 &
br=$!
cleanup() { kill "$br" "$fake" 2>/dev/null; wait "$br" "$fake" 2>/dev/null; }
trap cleanup EXIT
for _ in $(seq 50); do [ -e "/dev/shm${ring}" ] && break; sleep 0.2; done
"$check" "$ring" 10
rc=$?
exit $rc
