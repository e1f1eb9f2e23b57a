#!/usr/bin/env bash
# tools/setup.sh: install the Debian packages terravol needs (only those missing), then
# configure and build it in build/. Safe to run again: it does only what is left to do.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake pkg-config
  libembree-dev libassimp-dev liboctomap-dev libsundials-dev libomp-dev
  libcmocka-dev libjansson-dev libplplot-dev plplot-driver-cairo libgdal-dev libpng-dev
  libmicrohttpd-dev libcurl4-openssl-dev python3)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -q
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q "${missing[@]}"
fi

cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build -j "$(nproc)"
