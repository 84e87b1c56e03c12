#!/usr/bin/env bash
# run_hil.sh BINDIR KERNEL_CACHE TEST_EXE EMU_EXE [EXTRA_EXE...]
# Runs the vcan HIL scenarios. Where this host can have vcan0, natively; otherwise (as here: the
# machine's kernel has no CAN) inside a qemu VM booted with Debian's kernel under TCG, with an
# initramfs holding busybox-static, the can/can-raw/can-dev/vcan modules and the static test programs
# (docs/testing.md, "The closed loop in a VM"). The VM reports over its serial console; the
# candump log of the drive scenario comes back base64-encoded and is checked with can-utils' log2asc.
set -euo pipefail
bindir=$1 cache=$2 test_exe=$3 emu_exe=$4
shift 4
extra=("$@")
logdir="$bindir/hil-logs"
rm -rf "$logdir"
mkdir -p "$logdir"
fail() { echo "run_hil: $*" >&2; exit 1; }

check_log() {
  local log="$logdir/DriveOdometryAndStop.log"
  [ -s "$log" ] || fail "no candump log came back ($log)"
  # Every line in candump -l format: (sec.usec) iface ID#DATA
  if grep -vqE '^\([0-9]+\.[0-9]{6}\) vcan0 [0-9A-F]{3,8}#([0-9A-F]{2})*R?$' "$log"; then
    grep -vE '^\([0-9]+\.[0-9]{6}\) vcan0 [0-9A-F]{3,8}#([0-9A-F]{2})*R?$' "$log" | head -3 >&2
    fail "candump log has malformed lines"
  fi
  grep -q ' 111#' "$log" || fail "candump log has no motion command"
  grep -q ' 221#' "$log" || fail "candump log has no motion state"
  if command -v log2asc >/dev/null; then
    log2asc -I "$log" -O "$logdir/drive.asc" vcan0 || fail "log2asc rejected the log"
    [ "$(grep -c ' Rx ' "$logdir/drive.asc")" -gt 100 ] || fail "log2asc found too few frames"
    echo "run_hil: candump log $(wc -l <"$log") lines, log2asc converted $(grep -c ' Rx ' "$logdir/drive.asc") frames"
  fi
}

if [ -e /sys/class/net/vcan0 ] || { ip link add dev vcan0 type vcan 2>/dev/null && ip link set vcan0 up; }; then
  echo "run_hil: native vcan0"
  MSVS_HIL_LOG_DIR="$logdir" MSVS_SCOUT_EMU="$emu_exe" "$test_exe"
  check_log
  if [ ${#extra[@]} -ge 3 ]; then
    MSVS_HIL_LOG_DIR="$logdir" MSVS_SCOUT_EMU="$emu_exe" MSVS_FIRMWARE="${extra[1]}" MSVS_HIL_CONFIG="${extra[2]}" "${extra[0]}"
  fi
  exit 0
fi

source "$(dirname "$0")/vm_lib.sh"
work="$bindir/hil-vm"
vm_setup "$cache" "$work"
vm_modules net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko
cp "$test_exe" "$work/root/bin/test_hil"
cp "$emu_exe" "$work/root/bin/msvs-scout-emu"
for e in "${extra[@]}"; do cp "$e" "$work/root/bin/"; done
here=$(cd "$(dirname "$0")" && pwd)
vm_dynamic stress-ng candump
cp "$here/stress_vm.sh" "$here/hil-stress.toml" "$work/root/bin/"
{
  vm_init_prologue
  cat <<'INIT'
for m in can can-raw can-dev vcan; do insmod /mod/$m.ko || echo "HIL: insmod $m failed"; done
ip link add dev vcan0 type vcan && ip link set vcan0 up || echo "HIL: vcan0 not created"
mkdir -p /tmp/logs
cd /tmp
MSVS_HIL_LOG_DIR=/tmp/logs MSVS_SCOUT_EMU=/bin/msvs-scout-emu /bin/test_hil --gtest_color=no
rc=$?
if [ -x /bin/test_hil_loop ]; then
  MSVS_HIL_LOG_DIR=/tmp/logs /bin/test_hil_loop --gtest_color=no || rc=1
  echo "HIL-FW-LOG-BEGIN"; tail -40 /tmp/logs/msvs-run.log; echo "HIL-FW-LOG-END"
  echo "STRESS: begin (20 s of guest time)"
  sh /bin/stress_vm.sh 20 || rc=1
fi
echo "HIL-LOG-BEGIN"
gzip -c /tmp/logs/DriveOdometryAndStop.log | base64
echo "HIL-LOG-END"
echo "HIL-RC=$rc"
poweroff -f
INIT
} >"$work/root/init"
vm_boot 1400
sed -n '/^HIL-LOG-BEGIN$/,/^HIL-LOG-END$/p' "$work/console.txt" | sed '1d;$d' | base64 -d 2>/dev/null |
  gunzip >"$logdir/DriveOdometryAndStop.log" 2>/dev/null || true
sed '/^HIL-LOG-BEGIN$/,/^HIL-LOG-END$/d' "$work/console.txt"
[ "$vm_rc" = 0 ] || fail "HIL scenarios failed in the VM (exit $vm_rc)"
check_log
echo "run_hil: all scenarios passed in the VM"
