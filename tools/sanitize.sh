#!/usr/bin/env bash
# Sanitizer runs of the unit and integration tests (issue 11): ASan+UBSan and TSan builds in
# build-asan/ and build-tsan/, each running `ctest -LE "long|browser"`.
#
#   tools/sanitize.sh [address|thread|all] [components]
#
# components: a KESTREL_COMPONENTS list; "all" (the default) builds every component folder, as
# the plain build does. The old quick set `runtime;demo;recorder;security;octomap_mapper;dstar_planner`
# covers the runtime and its DDS integration tests (integration_runtime_test needs `demo`).
# Cyclone DDS itself is not instrumented; reports whose stack is entirely inside libddsc are
# suppressed (tools/sanitizers/*.supp), Kestrel frames never are.
#
# Environment:
#   KESTREL_JOBS                 build and ctest jobs (default 1: the machine is shared)
#   KESTREL_NICE                 nice level of configure, build and tests (default 5)
#   KESTREL_SANITIZE_DIR_SUFFIX  build-asan<suffix>/build-tsan<suffix>, so two people can run
#                                different component sets at once
#   KESTREL_BUILD_TARGETS        space-separated targets to build instead of everything, in
#                                order (a slow machine can run part of the suite first)
#   KESTREL_CTEST_REGEX          only tests matching it (`ctest -R`)
#   KESTREL_CTEST_EXCLUDE_LABELS labels not run (`ctest -LE`, default "long|browser"; set it to
#                                "browser" with a KESTREL_CTEST_REGEX to run one long test)
set -euo pipefail
cd "$(dirname "$0")/.."
which="${1:-all}"
components="${2:-all}"
if [[ "$components" == "all" ]]; then components=""; fi
jobs="${KESTREL_JOBS:-1}"
nice="nice -n ${KESTREL_NICE:-5}"
exclude="${KESTREL_CTEST_EXCLUDE_LABELS-long|browser}"

run_one() {
  local kind="$1" dir="build-$2${KESTREL_SANITIZE_DIR_SUFFIX:-}" domain_base="$3"
  # RelWithDebInfo puts the build directory into the debug info, so ccache only hits within one
  # directory unless the build directory is hashed out (the sources are the same checkout).
  export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
  $nice cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DKESTREL_SANITIZE="$kind" \
    -DKESTREL_COMPONENTS="$components" -DKESTREL_TEST_DOMAIN_BASE="$domain_base" \
    $(command -v ccache >/dev/null && echo -DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
  if [[ -n "${KESTREL_BUILD_TARGETS:-}" ]]; then
    local target
    for target in $KESTREL_BUILD_TARGETS; do $nice cmake --build "$dir" -j"$jobs" --target "$target"; done
  else
    $nice cmake --build "$dir" -j"$jobs"
  fi
  local filter=()
  if [[ -n "${KESTREL_CTEST_REGEX:-}" ]]; then filter+=(-R "$KESTREL_CTEST_REGEX"); fi
  if [[ -n "$exclude" ]]; then filter+=(-LE "$exclude"); fi
  $nice ctest --test-dir "$dir" "${filter[@]}" -j"$jobs" --output-on-failure
}

export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1"
export LSAN_OPTIONS="suppressions=$PWD/tools/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export TSAN_OPTIONS="suppressions=$PWD/tools/sanitizers/tsan.supp:halt_on_error=1:second_deadlock_stack=1"

case "$which" in
  # Test domains: the plain build numbers from 100, ASan from 1, TSan from 176 (wrapping to 1),
  # so a sanitizer run next to a plain test run never shares a test's domain.
  address) run_one address asan 1 ;;
  thread) run_one thread tsan 176 ;;
  all) run_one address asan 1; run_one thread tsan 176 ;;
  *) echo "usage: tools/sanitize.sh [address|thread|all] [components|all]" >&2; exit 2 ;;
esac
