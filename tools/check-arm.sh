#!/usr/bin/env bash
# ARM (aarch64) portability check of every component library source: each translation unit of
# an existing x86-64 build (its compile_commands.json) is re-parsed and type-checked by Debian's
# aarch64 cross compiler (-fsyntax-only), so an x86 intrinsic outside its `#if` guard, an
# x86-only header or a `-m` flag baked into library code fails here. Dependencies' headers are
# the host's (Eigen, OpenCV, Cyclone, OctoMap and Ceres headers are architecture-neutral apart
# from configuration macros). Tests are skipped: they only run on the build host.
#
#   tools/check-arm.sh [build-dir]      (default: build; installs g++-aarch64-linux-gnu if missing)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
[ -f "$build/compile_commands.json" ] || { echo "check-arm: no $build/compile_commands.json (build first)" >&2; exit 2; }
if ! command -v aarch64-linux-gnu-g++ >/dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q g++-aarch64-linux-gnu >/dev/null
fi
exec python3 - "$build" <<'PY'
import json, shlex, subprocess, sys
build = sys.argv[1]
units = [c for c in json.load(open(f"{build}/compile_commands.json"))
         if "/components/" in c["file"] and "/test/" not in c["file"] and c["file"].endswith(".cpp")]
host_only = {"-o", "-MF", "-MT"}
failed = []
for unit in units:
    args, keep, skip = shlex.split(unit["command"]), [], False
    for a in args[1:]:
        if skip:
            skip = False
        elif a in host_only:
            skip = True
        elif a != "-MD" and not a.endswith(("c++", "g++")):
            keep.append(a)
    cmd = ["aarch64-linux-gnu-g++", "-fsyntax-only", *keep, "-idirafter", "/usr/include",
           "-idirafter", "/usr/include/x86_64-linux-gnu", "-isystem", "/usr/include/x86_64-linux-gnu/opencv4"]
    r = subprocess.run(cmd, cwd=unit["directory"], capture_output=True, text=True)
    if r.returncode != 0:
        failed.append(unit["file"])
        sys.stderr.write(f"== {unit['file']}\n{r.stderr}\n")
print(f"check-arm: {len(units) - len(failed)}/{len(units)} component sources compile for aarch64")
sys.exit(1 if failed else 0)
PY
