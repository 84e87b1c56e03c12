#!/usr/bin/env bash
# run_systemd.sh BUILD_DIR CACHE_DIR EMULATOR: the robot service under a real systemd. A Debian 12 root file
# system with systemd (scripts/build-vm-rootfs.sh, cached) gets msvs by `cmake --install`, exactly as
# the README tells a robot owner, and boots as the initramfs of Debian's kernel under qemu (the HIL
# VM's, tests/hil/vm_lib.sh). The driver unit (driver.sh) runs the checks through systemctl and
# reports on the serial console.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=$(cd "$1" && pwd)
cache=$(cd "$2" && pwd)
emu=$3
# shellcheck source=../hil/vm_lib.sh
source "$here/../hil/vm_lib.sh"
tar=$cache/systemd-rootfs.tar
[ -s "$tar" ] || vm_fail "no $tar: run scripts/build-vm-rootfs.sh (scripts/setup.sh does)"
vm_kernel=$(ls "$cache"/root/boot/vmlinuz-* 2>/dev/null | head -1 || true)
[ -n "$vm_kernel" ] || vm_fail "no kernel in $cache: run scripts/fetch-kernel.sh (scripts/setup.sh does)"
vm_mods="$cache/root/lib/modules/${vm_kernel##*vmlinuz-}/kernel"
vm_work=$build/tests/systemd/vm
rm -rf "$vm_work"
mkdir -p "$vm_work/root"
tar -xf "$tar" -C "$vm_work/root"
root=$vm_work/root
DESTDIR=$root cmake --install "$build" >/dev/null
mkdir -p "$root/opt/msvs-test/mod"
cp "$here/driver.sh" "$here/pose_at_goal.sh" "$here/desk.toml" "$here/robot.toml" "$emu" "$root/opt/msvs-test/"
chmod +x "$root/opt/msvs-test/driver.sh"
for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
  cp "$vm_mods/$m" "$root/opt/msvs-test/mod/"
done
cp "$here/msvs-systemd-test.service" "$root/etc/systemd/system/"
ln -sf /etc/systemd/system/msvs-systemd-test.service "$root/etc/systemd/system/multi-user.target.wants/"
# Quiet, quick boot: no getty on the test console, the machine id and hostname preset.
ln -sf /dev/null "$root/etc/systemd/system/serial-getty@ttyS0.service"
ln -sf /dev/null "$root/etc/systemd/system/getty@tty1.service"
echo msvs-vm >"$root/etc/hostname"
ln -sf /lib/systemd/systemd "$root/init"
vm_mem=${MSVS_SYSTEMD_VM_MEM:-1024}
vm_append="systemd.show_status=0"
vm_boot "${MSVS_SYSTEMD_VM_TIMEOUT:-1500}"
grep '^SD: ' "$vm_work/console.txt" || true
echo "run_systemd: the VM reported $vm_rc failed checks"
[ "$vm_rc" = 0 ]
