#!/bin/sh
# The test command (README, CI): install, build, run every test that is not labelled long.
# Long tests (soak, full mission suite): tools/test.sh -L long
set -eu
cd "$(dirname "$0")/.."
tools/build.sh
if [ "$#" -eq 0 ]; then set -- -LE long; fi
ctest --test-dir build -j"${KESTREL_JOBS:-2}" --output-on-failure --timeout 900 "$@"
