#!/usr/bin/env bash
# Fuzzes every input surface with libFuzzer (clang 14, ASan + UBSan) for a set time per target,
# one target after the other, and prints the executions each reached. New crashes land in
# fuzz/corpus/<target>/crash-* (commit them: ctest replays that directory from then on).
#
#   scripts/fuzz.sh [--seconds N] [--runs N] [--build DIR] [TARGET ...]
#
# A target stops after --seconds or, when given, after --runs executions, whichever comes first.
#
# Targets: predict_request_fuzzer predict_bytes_fuzzer hd_map_json_fuzzer hd_map_prepare_fuzzer
#          osm_xml_fuzzer osm_pbf_fuzzer tiled_lane_store_fuzzer lanelet2_fuzzer
#          scenario_csv_fuzzer (default: all). Working corpora stay in DIR/corpus/<target>.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=300
runs=-1
build=build/fuzz
targets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    -*) echo "unknown option $1" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
[[ ${#targets[@]} -gt 0 ]] || targets=(predict_request_fuzzer predict_bytes_fuzzer hd_map_json_fuzzer
                                       hd_map_prepare_fuzzer osm_xml_fuzzer osm_pbf_fuzzer
                                       tiled_lane_store_fuzzer lanelet2_fuzzer scenario_csv_fuzzer)

scripts/install-deps.sh
# libFuzzer comes with clang's runtime libraries; only this script needs them.
if ! dpkg -s clang-14 libclang-rt-14-dev >/dev/null 2>&1; then
  sudo_cmd=""; [[ $(id -u) -eq 0 ]] || sudo_cmd="sudo"
  $sudo_cmd apt-get install -y --no-install-recommends clang-14 libclang-rt-14-dev
fi

export CCACHE_BASEDIR="$PWD"
CC=clang-14 CXX=clang++-14 cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DHIVT_FUZZ=ON -DHIVT_SANITIZE=address,undefined -DHIVT_BUILD_TESTS=OFF -DHIVT_BUILD_BENCH=OFF \
  -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link" >/dev/null
cmake --build "$build" -j "$(nproc)" --target make_predict_seeds "${targets[@]}"
# Small real seeds (a few agents, lanes or ways; fuzz/seeds/): mutations of multi-megabyte files
# would run a few hundred times a second. ctest replays the whole files as well.
"$build/fuzz/make_predict_seeds" data/scenes "$build/seeds/predict_request" 4 >/dev/null

seeds_of() {
  case "$1" in
    predict_request_fuzzer) echo "$build/seeds/predict_request" ;;
    *) echo "fuzz/seeds/$1" ;;
  esac
}

export ASAN_OPTIONS="detect_leaks=1:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:${UBSAN_OPTIONS:-}"
summary=()
status=0
for target in "${targets[@]}"; do
  work="$build/corpus/$target"
  mkdir -p "$work"
  # Seeds as a corpus directory of their own: libFuzzer reads directories, and writes new
  # inputs into the first one only (the working corpus).
  seed_dir="$build/seed_links/$target"
  rm -rf "$seed_dir"; mkdir -p "$seed_dir"
  for seed in $(seeds_of "$target"); do
    if [[ -d "$seed" ]]; then cp "$seed"/* "$seed_dir"/; else cp "$seed" "$seed_dir"/; fi
  done
  log="$build/$target.log"
  echo "== $target: ${seconds} s" >&2
  started=$SECONDS
  if "$build/fuzz/$target" -max_total_time="$seconds" -runs="$runs" -print_final_stats=1 \
      -max_len=16384 -timeout=30 -rss_limit_mb=4096 -artifact_prefix="fuzz/corpus/$target/" \
      "$work" "fuzz/corpus/$target" "$seed_dir" > "$log" 2>&1; then
    result=ok
  else
    result="FAILED (see $log; the input is in fuzz/corpus/$target/)"
    status=1
  fi
  executions=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | awk '{print $2}' | tail -1)
  summary+=("$(printf '%-24s %12s executions in %5d s  %s' "$target" "${executions:-?}" \
                "$((SECONDS - started))" "$result")")
done
printf '%s\n' "${summary[@]}"
exit $status
