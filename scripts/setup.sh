#!/usr/bin/env bash
# Installs what msvs needs from Debian's archive (only when something is missing) and fetches the
# third-party data the tests read. Idempotent; run as root (or with sudo available).
set -euo pipefail
cd "$(dirname "$0")/.."

HOST_PKGS=(
  cmake g++ make pkg-config file git
  libeigen3-dev libtiff-dev libpng-dev zlib1g-dev libzstd-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libtomlplusplus-dev nlohmann-json3-dev
  libopencv-dev libvisp-dev visp-images-data
  crossbuild-essential-arm64 qemu-user-static
  libtorch-dev
  qemu-system-x86 busybox-static can-utils cpio clang clang-format libclang-rt-14-dev
  libaravis-dev libusb-1.0-0-dev aravis-tools libxml2-dev
  systemd stress-ng python3 mmdebstrap
  slurmctld slurmd slurm-client munge
  cyclonedds-dev cyclonedds-tools rosidl-cmake python3-rosidl rosidl-tools
  libfastrtps-dev libfastcdr-dev fastddsgen default-jre-headless
)
# Target libraries for the static aarch64 build (multiarch).
ARM_PKGS=(libtiff-dev:arm64 libpng-dev:arm64 zlib1g-dev:arm64 libzstd-dev:arm64 cyclonedds-dev:arm64)

SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO=sudo; fi

missing() {
  local out=()
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || out+=("$p")
  done
  echo "${out[@]:-}"
}

need_host=$(missing "${HOST_PKGS[@]}")
need_arm=""
if ! dpkg --print-foreign-architectures | grep -qx arm64; then
  $SUDO dpkg --add-architecture arm64
  need_arm="${ARM_PKGS[*]}"
else
  need_arm=$(missing "${ARM_PKGS[@]}")
fi
if [ -n "$need_host" ] || [ -n "$need_arm" ]; then
  echo "setup: installing: $need_host $need_arm"
  $SUDO apt-get update -qq
  # shellcheck disable=SC2086
  [ -z "$need_host" ] || DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $need_host
  # --no-remove: a multiarch install must never take host packages away.
  # shellcheck disable=SC2086
  [ -z "$need_arm" ] || DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends --no-remove $need_arm
fi

# Node.js runs the telemetry tests' independent readers (npm @mcap/core, @foxglove/ws-protocol):
# Debian's nodejs and npm unless a Node.js is installed already.
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  echo "setup: installing nodejs npm"
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends nodejs npm
fi
# The pinned packages (tests/telemetry/package-lock.json), kept in tests/telemetry/node_modules and
# reused offline once installed.
if [ ! -f tests/telemetry/node_modules/.package-lock.json ] ||
  [ tests/telemetry/package-lock.json -nt tests/telemetry/node_modules/.package-lock.json ]; then
  npm ci --prefix tests/telemetry --no-audit --no-fund --ignore-scripts --loglevel=error
fi

bash scripts/fetch-data.sh
bash scripts/fetch-kernel.sh
bash scripts/build-vm-rootfs.sh
