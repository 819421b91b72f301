#!/bin/sh
# CTest driver: write a sample with Kestrel, read it with @mcap/core. Exit 77 = skipped.
# Usage: run_conformance.sh WRITE_SAMPLE_EXE OUT_DIR [REAL_MCAP]
set -eu
here=$(cd "$(dirname "$0")" && pwd)
if ! command -v node >/dev/null 2>&1; then echo "SKIP: node not installed"; exit 77; fi
if [ ! -d "$here/node_modules/@mcap/core" ] || [ ! -d "$here/node_modules/fzstd" ]; then
  echo "SKIP: @mcap/core not installed (run: cd $here && npm ci)"; exit 77
fi
mkdir -p "$2"
for compression in zstd none; do
  "$1" "$2/kestrel_$compression.mcap" "$2/kestrel_$compression.expected.json" "$compression"
  node "$here/list_mcap.mjs" "$2/kestrel_$compression.mcap" "$2/kestrel_$compression.expected.json" \
    > "$2/kestrel_$compression.node.json"
  echo "@mcap/core read kestrel_$compression.mcap: OK"
done
# The real rosbag2 file must also parse with the reference reader (sanity of the harness).
if [ $# -ge 3 ] && [ -f "$3" ]; then node "$here/list_mcap.mjs" "$3" > "$2/nav2.node.json"; fi
echo "conformance OK"
