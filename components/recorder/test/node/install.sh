#!/bin/sh
# Installs @mcap/core for the conformance test (CMake target kestrel_mcap_node_deps). Fail-soft:
# without the npm registry the test is skipped, the build does not fail.
cd "$(dirname "$0")"
if [ ! -d node_modules/@mcap/core ] || [ package-lock.json -nt node_modules/.package-lock.json ]; then
  npm ci --no-audit --no-fund --loglevel=error || echo "kestrel_mcap_node_deps: npm ci failed; mcap_node_conformance will be skipped" >&2
fi
exit 0
