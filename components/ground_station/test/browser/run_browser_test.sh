#!/bin/sh
# CTest driver for the browser tests: run_browser_test.sh [SCRIPT.mjs] (default ground_browser.mjs).
# Exit 77 = skipped (tool missing), 0 = pass, 1 = fail.
here=$(cd "$(dirname "$0")" && pwd)
web="$here/../../web"
command -v node >/dev/null 2>&1 || { echo "SKIP: node not installed"; exit 77; }
[ -x /usr/bin/chromium ] || { echo "SKIP: /usr/bin/chromium not installed (apt-get install chromium)"; exit 77; }
[ -d "$web/node_modules/playwright-core" ] || { echo "SKIP: playwright-core missing (cd $web && npm ci)"; exit 77; }
[ -x "${KESTREL_BIN:-}" ] || { echo "SKIP: KESTREL_BIN not set to the kestrel binary"; exit 77; }
exec node "$here/${1:-ground_browser.mjs}"
