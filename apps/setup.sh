#!/usr/bin/env bash
# Installs calbench's build and run dependencies from Debian 12's archive.
# Idempotent: packages already present are left alone; nothing else is
# downloaded. Run as root on a fresh Debian 12 (bookworm) machine.
set -euo pipefail

PACKAGES=(
  # toolchain
  g++ cmake ninja-build pkg-config git
  # computation
  libeigen3-dev libceres-dev libopencv-dev libopencv-contrib-dev
  libmrcal-dev mrcal libapriltag-dev libvtk9-dev
  # zlib: the crc32 of a .cameramodel's optimization_inputs archive; compressed MetaImage volumes
  zlib1g-dev
  # report figures: Debian's VTK renders offscreen through X11/GLX only, so a
  # machine without a display gets a virtual one (rigs/display starts Xvfb)
  # with Mesa's software GLX
  xvfb xauth libx11-dev libgl1-mesa-dri libglx-mesa0
  # hardware (libgpiod 1.6 with the C++ bindings)
  libgpiod-dev
  # formats, command line, logging, hashing
  # statistics: Boost.Math's distributions (header-only; libcal/chain/statistics.cc)
  libboost-dev
  nlohmann-json3-dev libvalijson-dev libcli11-dev libspdlog-dev libfmt-dev libssl-dev libyaml-cpp-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev python3-numpy
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "setup: all ${#PACKAGES[@]} packages present"
  exit 0
fi

if [[ $(id -u) -ne 0 ]]; then
  echo "setup: missing packages: ${missing[*]}" >&2
  echo "setup: run this script as root (or install them with apt-get)" >&2
  exit 1
fi

echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
