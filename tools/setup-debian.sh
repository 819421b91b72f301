#!/bin/sh
# Installs every Debian 12 package Kestrel needs to build, test and run. Idempotent.
set -eu
PKGS="build-essential cmake ninja-build ccache pkg-config git \
  cyclonedds-dev cyclonedds-tools libcycloneddsidl0 \
  libopencv-dev liboctomap-dev libeigen3-dev libceres-dev libyaml-cpp-dev \
  libgtest-dev libgmock-dev libembree-dev libzstd-dev libompl-dev \
  chromium \
  libwebsocketpp-dev libasio-dev nlohmann-json3-dev openssl iproute2 procps \
  clang libclang-rt-dev llvm"
# clang + libclang-rt-dev (libFuzzer and the ASan/UBSan runtimes) + llvm (llvm-symbolizer for
# readable sanitizer stacks): the fuzz targets, tools/fuzz.sh and tools/fuzz-smoke.sh.
SUDO=""
if [ "$(id -u)" != "0" ]; then SUDO="sudo"; fi
missing=""
for p in $PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "kestrel setup: installing$missing"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends $missing
else
  echo "kestrel setup: all packages present"
fi
