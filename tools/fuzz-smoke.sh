#!/usr/bin/env bash
# CI smoke run of the libFuzzer targets (docs/reliability.md, "Fuzzing"): a clean clang +
# ASan/UBSan build of only the fuzz targets in build-fuzz-smoke/ (ccache on), then every target
# for SMOKE_SECONDS (default 15) from the committed seed corpus with a fixed seed (-seed=1).
# Exits non-zero on any crash, leak, timeout (> 10 s per input), OOM or a target that did not
# build; prints executions, coverage and corpus size per target (tools/fuzz.sh does the work).
#
#   tools/fuzz-smoke.sh                 # CI: KESTREL_JOBS=2 tools/fuzz-smoke.sh
#   SMOKE_SECONDS=5 tools/fuzz-smoke.sh kitti launch_file
#
# The build dir is removed first so the run always starts from the committed corpus only (the
# grown corpus of a previous run would make the effort depend on history); ccache keeps the
# rebuild cheap. Set SMOKE_KEEP=1 to reuse an existing build dir.
set -euo pipefail
cd "$(dirname "$0")/.."
export FUZZ_BUILD=${FUZZ_BUILD:-build-fuzz-smoke}
[ -n "${SMOKE_KEEP:-}" ] || rm -rf "$FUZZ_BUILD"
export FUZZ_ARGS="-seed=1 ${FUZZ_ARGS:-}"
start=$(date +%s)
set +e
tools/fuzz.sh "${SMOKE_SECONDS:-15}" "$@"
rc=$?
set -e
echo "fuzz smoke: wall time $(( $(date +%s) - start )) s (build + run), exit $rc"
exit $rc
