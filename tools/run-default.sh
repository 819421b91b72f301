#!/bin/sh
# The main job (README): install, build, and fly the default scenario — the thesis's
# experiment-1 mission in simulation — writing the report and pictures to out/experiment1.
set -eu
cd "$(dirname "$0")/.."
tools/build.sh
OUT="${1:-out/experiment1}"
export CYCLONEDDS_URI="${CYCLONEDDS_URI:-file://$PWD/config/cyclonedds/loopback.xml}"
exec build/bin/kestrel mission run config/missions/experiment1.yaml --out "$OUT"
