#!/bin/sh
# Bundles web/src into web/dist/app.js with esbuild (npm). Called by the CMake target
# kestrel_ground_web. Without npm/network it keeps the committed bundle and says so, so a build
# never fails for lack of the registry.
set -u
cd "$(dirname "$0")"
if [ ! -x node_modules/.bin/esbuild ] || [ package-lock.json -nt node_modules/.package-lock.json ]; then
  if ! npm ci --no-audit --no-fund --loglevel=error; then
    echo "kestrel_ground_web: npm ci failed; keeping the committed web/dist/app.js" >&2
    exit 0
  fi
fi
node_modules/.bin/esbuild src/main.js --bundle --minify --format=iife --target=es2020 \
  --legal-comments=eof --log-level=warning --outfile=dist/app.js || exit 1
cp node_modules/three/LICENSE dist/THREE_LICENSE.txt
