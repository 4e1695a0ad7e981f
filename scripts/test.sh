#!/usr/bin/env bash
# The README's test command: installs dependencies, builds the ci preset (Debug, ASan+UBSan,
# warnings as errors), runs the layering, format and no-sleep checks, then every test (the
# 10-minute soak included), then the concurrent parts again under ThreadSanitizer.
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

cmake --preset ci
cmake --build --preset ci -j "$(nproc)"
ctest --preset ci -j "$(nproc)"

# The batcher, scheduler, region cache and HD map store under ThreadSanitizer: torch-free test
# binaries, synchronised through common/mutex.h (docs/reliability.md, "Sanitizers").
cmake --preset tsan -DHIVT_BUILD_BENCH=OFF >/dev/null
cmake --build --preset tsan -j "$(nproc)" --target hivt_serving_test hivt_map_test
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:${TSAN_OPTIONS:-}"
build/tsan/tests/serving/hivt_serving_test
build/tsan/tests/map/hivt_map_test --gtest_filter='RegionCache*:HdMapStore*:LaneIndex*'
