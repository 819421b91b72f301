#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz with clang in build-fuzz/ and runs each one.
#
#   tools/fuzz.sh            # every target 30 s
#   tools/fuzz.sh 600        # the documented longer run (10 min per target)
#   tools/fuzz.sh 60 mcap cdr   # only some targets
#   tools/fuzz-smoke.sh      # the CI smoke run (its own build dir, 15 s per target, fixed seed)
#
# The seed corpus (tests/fuzz/corpus/<name>) is read-only input; new inputs go to
# build-fuzz/fuzz-corpus/<name>. Crashes are written to build-fuzz/fuzz-artifacts/<name>/;
# copy a reproducer into tests/fuzz/regressions/<name>/ so the g++ build replays it (CTest
# fuzz_<name>_replay). Environment: JOBS (build parallelism, default KESTREL_JOBS or 1),
# FUZZ_BUILD (build dir, default build-fuzz), FUZZ_ARGS (extra libFuzzer flags),
# KESTREL_FUZZ_COMPONENTS (component folders to configure), FUZZ_NO_BUILD=1 (run what is built,
# e.g. while another build runs). ccache is used when installed.
# Exit status: 0 only if every target ran its time without a crash, leak, timeout or OOM.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-30}
shift || true
ALL_TARGETS=(parameters calibration trajectory euroc kitti launch_file mcap octree_delta cdr)
TARGETS=("$@")
[ ${#TARGETS[@]} -eq 0 ] && TARGETS=("${ALL_TARGETS[@]}")
BUILD=${FUZZ_BUILD:-build-fuzz}
JOBS=${JOBS:-${KESTREL_JOBS:-1}}
COMPONENTS=${KESTREL_FUZZ_COMPONENTS:-demo;datasets;recorder;octomap_mapper}
SAN="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g"

command -v clang++ >/dev/null || { echo "fuzz: clang++ not found (tools/setup-debian.sh installs clang)" >&2; exit 2; }
LAUNCHER=()
if command -v ccache >/dev/null; then
  export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$PWD}
  LAUNCHER=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi
if [ ! -f "$BUILD/build.ninja" ]; then
  cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "${LAUNCHER[@]}" \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_C_FLAGS="$SAN" -DCMAKE_CXX_FLAGS="$SAN" \
    -DKESTREL_FUZZ=ON -DKESTREL_BUILD_TESTS=ON -DKESTREL_COMPONENTS="$COMPONENTS"
fi
build_start=$(date +%s)
[ -n "${FUZZ_NO_BUILD:-}" ] || cmake --build "$BUILD" -j"$JOBS" --target $(printf 'fuzz_%s ' "${TARGETS[@]}")
echo "=== build: $(( $(date +%s) - build_start )) s"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
status=0
summary=()
for t in "${TARGETS[@]}"; do
  corpus="$BUILD/fuzz-corpus/$t"
  artifacts="$BUILD/fuzz-artifacts/$t"
  mkdir -p "$corpus" "$artifacts"
  log="$BUILD/fuzz-$t.log"
  echo "=== fuzz_$t for ${SECONDS_PER_TARGET} s (log $log)"
  if [ ! -x "$BUILD/bin/fuzz_$t" ]; then
    line=$(printf '%-13s NOT BUILT (a dependency of tests/fuzz is missing from KESTREL_FUZZ_COMPONENTS)' "$t")
    echo "$line"; summary+=("$line"); status=1; continue
  fi
  set +e
  # -rss_limit_mb / -timeout: a leak or a hang is a finding, like a crash.
  "$BUILD/bin/fuzz_$t" -max_total_time="$SECONDS_PER_TARGET" -timeout=10 -rss_limit_mb=2048 \
    -max_len=65536 -print_final_stats=1 -artifact_prefix="$artifacts/" ${FUZZ_ARGS:-} \
    "$corpus" "tests/fuzz/corpus/$t" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  rate=$(grep -o 'exec/s: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo "?")
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+' || echo "?")
  # corp: libFuzzer's in-memory corpus at the end (seeds + new inputs, after its reduction).
  corp=$(grep -oE 'corp: [0-9]+/[0-9]+[a-zA-Z]*' "$log" | tail -1 | cut -d' ' -f2 || echo "?")
  files=$(find "$corpus" -type f | wc -l)
  bytes=$(du -sb "$corpus" | cut -f1)
  crashes=$(find "$artifacts" -type f | wc -l)
  line=$(printf '%-13s rc=%-3s execs=%-9s exec/s=%-6s cov=%-6s corp=%-12s new=%s files (%s bytes) artifacts=%s' \
         "$t" "$rc" "$execs" "$rate" "$cov" "$corp" "$files" "$bytes" "$crashes")
  echo "$line"
  summary+=("$line")
  [ "$rc" -ne 0 ] && status=1 && grep -E 'ERROR|SUMMARY|==[0-9]+==|terminate' "$log" | head -5
done
echo
echo "=== summary (${SECONDS_PER_TARGET} s per target)"
printf '%s\n' "${summary[@]}"
exit $status
