#!/usr/bin/env bash
# The README's test command: installs dependencies, runs the layering, format and no-sleep checks,
# builds the lock-annotated libraries with clang (-Wthread-safety) and runs clang-tidy on the
# changed files, builds the ci preset (Debug, ASan+UBSan, warnings as errors), then runs every
# test (the 10-minute soak included), then the concurrent parts again under ThreadSanitizer, then
# the Docker image (built with podman, started and checked).
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/install-deps.sh
export CCACHE_BASEDIR="$PWD"  # cache hits across clones in other folders
export CCACHE_NOHASHDIR=1
# libtorch and gRPC allocate at start and keep it; leak reports there are not ours.
export ASAN_OPTIONS="detect_leaks=0:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:${UBSAN_OPTIONS:-}"

scripts/check-layering.sh
scripts/format.sh --check
if git grep -n 'sleep_for' -- tests/ ; then
  echo "tests must not sleep to synchronise (use absl::Notification, FakeClock)"
  exit 1
fi

# The lock annotations (ABSL_GUARDED_BY, ABSL_EXCLUSIVE_LOCKS_REQUIRED) are checked by clang's
# -Wthread-safety only, as errors: the clang preset builds the libraries of the annotated classes
# and the torch-free test binaries. The other tests that lock live in binaries that need libtorch
# or hivt-server, which this stage does not build: they are compiled with -fsyntax-only, by their
# own compile commands. The generated headers are built for these and for clang-tidy.
cmake --preset clang >/dev/null
cmake --build --preset clang -j "$(nproc)" --target hivt_map hivt_serving hivt_service \
  hivt_serving_test hivt_map_test hivt_reflection_proto
/usr/bin/python3 - build/clang/compile_commands.json tests/service/predict_service_test.cc \
    tests/service/session_service_test.cc \
    tests/integration/fault_test.cc tests/soak/soak_test.cc <<'EOF'
import json, os, shlex, subprocess, sys
commands = {os.path.realpath(e["file"]): e for e in json.load(open(sys.argv[1]))}
for name in sys.argv[2:]:
    entry = commands[os.path.realpath(name)]
    subprocess.run(shlex.split(entry["command"]) + ["-fsyntax-only"], cwd=entry["directory"],
                   check=True)
EOF
# clang-tidy on the .cc files this change touches, with the clang build's compile commands.
scripts/clang-tidy.sh

cmake --preset ci
cmake --build --preset ci -j "$(nproc)"
# Every test binary appends its skipped tests to this log (tests/support/ci_skips.h). Under
# CI=true (CI runs with ../shared present) a skipped test fails: a green run ran every check.
export HIVT_TEST_SKIP_LOG="$PWD/build/ci/skipped-tests.log"
rm -f "$HIVT_TEST_SKIP_LOG"
if [[ "${CI:-}" =~ ^([Tt][Rr][Uu][Ee]|1)$ ]]; then
  echo "test.sh: CI=${CI}: a skipped test fails"
fi
print_skips() {
  if [[ -s "$HIVT_TEST_SKIP_LOG" ]]; then
    echo "test.sh: $(wc -l <"$HIVT_TEST_SKIP_LOG") test(s) skipped:"
    sort -u "$HIVT_TEST_SKIP_LOG" | awk -F'\t' '{ printf "  %s %s: %s\n", $1, $2, $3 }'
  else
    echo "test.sh: no test skipped"
  fi
}
ctest_status=0
ctest --preset ci -j "$(nproc)" || ctest_status=$?
print_skips
[[ $ctest_status -eq 0 ]] || exit "$ctest_status"

# The batcher, scheduler, region cache and HD map store under ThreadSanitizer: torch-free test
# binaries, synchronised through common/mutex.h (docs/reliability.md, "Sanitizers").
cmake --preset tsan -DHIVT_BUILD_BENCH=OFF >/dev/null
cmake --build --preset tsan -j "$(nproc)" --target hivt_serving_test hivt_map_test
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:${TSAN_OPTIONS:-}"
build/tsan/tests/serving/hivt_serving_test
build/tsan/tests/map/hivt_map_test --gtest_filter='RegionCache*:HdMapStore*:LaneIndex*'

# The image: built or reused with podman, started from its own filesystem and checked, also as
# two replicas behind nginx (docs/deployment.md).
scripts/test-image.sh
