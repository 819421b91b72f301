#!/usr/bin/env bash
# Real-time soak of the mission with the vehicle flying (tests/soak, issue 11 item 4).
#   tools/soak.sh [minutes]        default 10; BUILD=build-dir (default: build)
# $BUILD must be a Release build with runtime, stereo_sim, stereo_depth, features, stereo_odometry,
# graph_slam, octomap_mapper, dstar_planner and mission (tests/soak/README.md). Builds the test and
# `kestrel` there (one job), runs the ctest `soak_test` with KESTREL_SOAK_MINUTES, and leaves the
# samples in $BUILD/soak/ (rss.csv, stats.csv, minutes.csv, summary.json, launch.log).
# Exit code is ctest's.
set -euo pipefail
minutes="${1:-10}"
build="${BUILD:-build}"
if ! [[ "$minutes" =~ ^[0-9]+([.][0-9]+)?$ ]]; then
  echo "soak.sh: minutes must be a positive number, got '$minutes'" >&2
  exit 2
fi
# tests/soak/launch/soak_mission.yaml has legs for 12 minutes of soak plus start-up (the test
# rejects more too).
if awk -v m="$minutes" 'BEGIN { exit !(m <= 0 || m > 12) }'; then
  echo "soak.sh: minutes must be in (0, 12], got $minutes" >&2
  exit 2
fi
cd "$(dirname "$0")/.."
if [[ ! -f "$build/build.ninja" && ! -f "$build/Makefile" ]]; then
  echo "soak.sh: $build is not a configured build directory (set BUILD=...)" >&2
  exit 2
fi
cmake --build "$build" -j1 --target soak_test kestrel
if ! grep -q '^soak_test' <(ctest --test-dir "$build" -N -R '^soak_test$' 2>/dev/null | sed -n 's/^ *Test *#[0-9]*: //p'); then
  echo "soak.sh: $build has no soak_test (components missing: see tests/soak/README.md)" >&2
  exit 2
fi
KESTREL_SOAK_MINUTES="$minutes" ctest --test-dir "$build" -R '^soak_test$' --output-on-failure -V
