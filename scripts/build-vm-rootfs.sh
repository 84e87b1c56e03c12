#!/usr/bin/env bash
# A minimal Debian 12 root file system with systemd for the service tests (tests/systemd), built
# with mmdebstrap from Debian's archive into .cache/hil/systemd-rootfs.tar. Network at set-up time
# only: the tests read the cached tar. scripts/setup.sh runs it; a second run reuses the tar.
set -euo pipefail
cd "$(dirname "$0")/.."
out=.cache/hil/systemd-rootfs.tar
# systemd as init, udev, kmod and iproute2 for vcan, can-utils for candump, bash for the test driver,
# Cyclone DDS' runtime for msvs-ros2-bridge. A tar made from another list is made again.
pkgs=systemd,systemd-sysv,udev,kmod,iproute2,can-utils,libddsc0debian
[ -f "$out" ] && [ -s "$out" ] && [ "$(cat "$out.pkgs" 2>/dev/null)" = "$pkgs" ] && { echo "build-vm-rootfs: $out is there"; exit 0; }
rm -rf "$out" "$out.part.tar"  # a directory left by an older version of this script, or a partial tar
command -v mmdebstrap >/dev/null || { echo "build-vm-rootfs: mmdebstrap missing (apt-get install mmdebstrap)" >&2; exit 1; }
mkdir -p .cache/hil
mirror=${MSVS_DEBIAN_MIRROR:-http://deb.debian.org/debian}
# --format=tar: mmdebstrap otherwise picks the format from the name (a ".tmp" name is a directory).
mmdebstrap --variant=apt --format=tar --include="$pkgs" \
  --dpkgopt='path-exclude=/usr/share/man/*' --dpkgopt='path-exclude=/usr/share/doc/*' \
  --dpkgopt='path-exclude=/usr/share/locale/*' bookworm "$out.part.tar" "$mirror"
[ -f "$out.part.tar" ] || { echo "build-vm-rootfs: mmdebstrap wrote no tar" >&2; exit 1; }
mv "$out.part.tar" "$out"
echo "$pkgs" >"$out.pkgs"
echo "build-vm-rootfs: wrote $out ($(du -h "$out" | cut -f1))"
