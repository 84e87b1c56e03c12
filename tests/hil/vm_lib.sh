# vm_lib.sh: the test VM shared by run_hil.sh (vcan) and run_v4l2.sh (vivid). Debian's kernel under
# qemu TCG (no KVM: software emulation, docs/testing.md), an initramfs with busybox-static,
# the kernel modules a scenario needs and static test programs; the VM reports over its serial console
# and ends with a line HIL-RC=<exit code>. Sourced, not run.

vm_fail() { echo "${0##*/}: $*" >&2; exit 1; }

# vm_setup CACHE WORK: finds the kernel and busybox, prepares WORK/root. Sets vm_kernel, vm_mods, vm_work.
vm_setup() {
  local cache=$1
  vm_work=$2
  vm_kernel=$(ls "$cache"/root/boot/vmlinuz-* 2>/dev/null | head -1 || true)
  [ -n "$vm_kernel" ] || vm_fail "no kernel in $cache: run scripts/fetch-kernel.sh (scripts/setup.sh does)"
  command -v qemu-system-x86_64 >/dev/null || vm_fail "qemu-system-x86_64 missing: apt-get install qemu-system-x86"
  local busybox
  busybox=$(command -v busybox || true)
  [ -n "$busybox" ] && file -L "$busybox" | grep -q "statically linked" || vm_fail "busybox-static missing"
  vm_mods="$cache/root/lib/modules/${vm_kernel##*vmlinuz-}/kernel"
  rm -rf "$vm_work"
  mkdir -p "$vm_work/root"/{bin,proc,sys,dev,tmp,mod}
  cp "$busybox" "$vm_work/root/bin/busybox"
}

# vm_modules PATH...: kernel modules (relative to the kernel's module tree) into /mod of the VM.
vm_modules() {
  local m
  for m in "$@"; do
    [ -f "$vm_mods/$m" ] || vm_fail "module $m missing under $vm_mods"
    cp "$vm_mods/$m" "$vm_work/root/mod/"
  done
}

# vm_dynamic EXE...: a dynamically linked Debian program (stress-ng, candump) into /bin of the VM,
# with the shared libraries ldd lists and the dynamic loader.
vm_dynamic() {
  local exe lib
  for exe in "$@"; do
    exe=$(command -v "$exe") || vm_fail "$1 missing (scripts/setup.sh installs it)"
    cp "$exe" "$vm_work/root/bin/"
    for lib in $(ldd "$exe" | awk '/=> \//{print $3} /^[[:space:]]*\/lib/{print $1}'); do
      mkdir -p "$vm_work/root$(dirname "$lib")"
      cp -L "$lib" "$vm_work/root$lib"
    done
  done
}

# vm_init_prologue: the first lines of every VM's /init (busybox, proc, sys, dev, shm, pts).
vm_init_prologue() {
  cat <<'INIT'
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
mkdir -p /dev/shm /dev/pts
mount -t tmpfs shm /dev/shm
mount -t devpts devpts /dev/pts
INIT
}

# vm_boot TIMEOUT_S: packs WORK/root (its /init written by the caller) and boots it; the console goes
# to WORK/console.txt; sets vm_rc from the HIL-RC line. vm_mem (MB, default 512) and vm_append (more
# kernel arguments) are optional.
#
# The VM runs on deterministic virtual time: one vCPU under qemu's instruction counting
# (-icount shift=0: the guest clock advances 1 ns per guest instruction, a 1 GHz single-core
# computer whatever the host does; sleep=off: an idle guest jumps to its next timer). How loaded or
# slow the host is changes how long a test takes, not what the guest sees, so the closed loop
# behaves the same on every run. (qemu 7.2 does not bring up a second vCPU under -icount.)
# MSVS_VM_QEMU_ARGS replaces these options (e.g. "-smp 2" for qemu's multi-threaded TCG on
# wall-clock time).
vm_boot() {
  chmod +x "$vm_work/root/init"
  (cd "$vm_work/root" && find . | cpio -o -H newc --quiet | gzip -1 >"$vm_work/initrd.gz")
  echo "${0##*/}: booting $vm_kernel under qemu (TCG)"
  # shellcheck disable=SC2086
  timeout "$1" qemu-system-x86_64 -machine accel=tcg -cpu max -m "${vm_mem:-512}" -nographic -no-reboot ${MSVS_VM_QEMU_ARGS:--smp 1 -icount shift=0,sleep=off} \
    -kernel "$vm_kernel" -initrd "$vm_work/initrd.gz" -append "console=ttyS0 panic=-1 loglevel=3 ${vm_append:-}" \
    </dev/null >"$vm_work/console.log" 2>&1 || true
  tr -d '\r' <"$vm_work/console.log" >"$vm_work/console.txt"
  vm_rc=$(sed -n 's/^HIL-RC=\([0-9]*\)$/\1/p' "$vm_work/console.txt" | tail -1)
  [ -n "$vm_rc" ] || vm_fail "the VM did not report a result (see $vm_work/console.txt)"
}
