#!/bin/sh
# Installs the Debian packages (idempotent) and builds Kestrel (Release, Ninja, ccache) into build/.
set -eu
cd "$(dirname "$0")/.."
tools/setup-debian.sh
JOBS="${KESTREL_JOBS:-2}"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release ${KESTREL_CMAKE_ARGS:-}
cmake --build build -j"$JOBS"
