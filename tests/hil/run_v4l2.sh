#!/usr/bin/env bash
# run_v4l2.sh BINDIR KERNEL_CACHE TEST_EXE
# The V4L2 transport against the kernel's vivid driver, inside the test VM (vm_lib.sh) with vivid and
# its media modules (a host may have no vivid, and its error injection must not touch a shared host).
set -euo pipefail
bindir=$1 cache=$2 test_exe=$3
source "$(dirname "$0")/vm_lib.sh"
work="$bindir/v4l2-vm"
vm_setup "$cache" "$work"
media=(media/mc/mc.ko media/v4l2-core/videodev.ko media/common/videobuf2/videobuf2-common.ko
  media/common/videobuf2/videobuf2-v4l2.ko media/common/videobuf2/videobuf2-memops.ko
  media/common/videobuf2/videobuf2-vmalloc.ko media/common/videobuf2/videobuf2-dma-contig.ko
  media/common/v4l2-tpg/v4l2-tpg.ko media/v4l2-core/v4l2-dv-timings.ko media/rc/rc-core.ko
  media/cec/core/cec.ko media/test-drivers/vivid/vivid.ko)
vm_modules "${media[@]/#/drivers/}"
cp "$test_exe" "$work/root/bin/test_v4l2"
{
  vm_init_prologue
  cat <<'INIT'
for m in mc videodev videobuf2-common videobuf2-v4l2 videobuf2-memops videobuf2-vmalloc videobuf2-dma-contig \
         v4l2-tpg v4l2-dv-timings rc-core cec vivid; do
  insmod /mod/$m.ko || echo "V4L2: insmod $m failed"
done
cd /tmp
/bin/test_v4l2 --gtest_color=no
echo "HIL-RC=$?"
poweroff -f
INIT
} >"$work/root/init"
vm_boot 600
cat "$work/console.txt"
[ "$vm_rc" = 0 ] || vm_fail "the V4L2 scenario failed in the VM (exit $vm_rc)"
echo "run_v4l2: passed in the VM"
