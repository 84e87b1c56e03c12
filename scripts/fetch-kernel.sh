#!/usr/bin/env bash
# Debian's amd64 kernel for the vcan HIL VM, unpacked into .cache/hil/root without installing it
# (a host kernel may have CONFIG_CAN unset: docs/testing.md). Version: what
# linux-image-amd64 points to in the archive.
set -euo pipefail
cd "$(dirname "$0")/.."
HIL=.cache/hil
if ! ls "$HIL"/root/boot/vmlinuz-* >/dev/null 2>&1; then
  pkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
  if [ -z "$pkg" ]; then apt-get update -qq; pkg=$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image-[0-9]/{print $2; exit}'); fi
  mkdir -p "$HIL/deb"
  ( cd "$HIL/deb" && { apt-get download "$pkg" >/dev/null 2>&1 || { apt-get update -qq && apt-get download "$pkg"; }; } )
  dpkg -x "$HIL"/deb/"$pkg"_*.deb "$HIL/root"
fi
echo "kernel: $(ls "$HIL"/root/boot/vmlinuz-*)"
