#!/usr/bin/env bash
# The accuracy report of docs/accuracy.md: the trained HiVT-64 weights of models/ with map source
# HD, OSM (where an OSM region covers the scene) and none, and constant velocity, scored agent by
# agent on held-out logs (models/split-*.txt, scenes under HIVT_SHARED_DIR).
#   scripts/eval-accuracy.sh [--splits DIR] [--set NAME]... [--no-build] [OUT]
#     --splits DIR  split-{train,validation,test}.txt (default models/); refused with exit 2
#                   when a log is in two of them, before anything is built or run
#     --set NAME    the split(s) to evaluate: test (default) and/or validation; the first window
#                   of each log only (the windows of one log overlap in time)
#     --no-build    use build/release as it is
# Writes to OUT (default docs/accuracy): accuracy.md (per set, split by what the model cards list
# as training data: unseen / streets trained / seen; per group: agent and log counts,
# minADE/minFDE/MR at k = 1 and 6, bootstrap intervals, per-log table, what each model's card
# says it trained on), accuracy.csv, one client CSV per run (per class and horizon) and the chart.
# Which logs a shipped model trained on is in its card: numbers on those are numbers on seen data.
set -euo pipefail
cd "$(dirname "$0")/.."
shared=${HIVT_SHARED_DIR:-../shared}
splits_dir=models
sets=()
build=1
out=docs/accuracy
while [ $# -gt 0 ]; do
  case "$1" in
    --splits) splits_dir=$2; shift 2 ;;
    --set) sets+=("$2"); shift 2 ;;
    --no-build) build=0; shift ;;
    -*) echo "usage: $0 [--splits DIR] [--set test|validation]... [--no-build] [OUT]" >&2; exit 2 ;;
    *) out=$1; shift ;;
  esac
done
[ ${#sets[@]} -gt 0 ] || sets=(test)
python3 scripts/splits.py check --splits "$splits_dir"  # exit 2 naming a log in two splits
work=build/accuracy

if [ "$build" = 1 ]; then
  scripts/install-deps.sh
  export CCACHE_BASEDIR="$PWD"
  cmake --preset release >/dev/null
  cmake --build --preset release -j "$(nproc)" --target hivt-server hivt-client
fi
bin=${HIVT_BIN_DIR:-build/release}  # with server/hivt-server and client/hivt-client
export OPENBLAS_NUM_THREADS=1

scenes=()
set_args=()
for name in "${sets[@]}"; do
  mapfile -t found < <(python3 scripts/splits.py scenes "$name" --splits "$splits_dir" \
                         --shared "$shared" --first-window)
  [ ${#found[@]} -gt 0 ] || { echo "eval-accuracy: no scenes in set $name" >&2; exit 1; }
  scenes+=("${found[@]}")
  names=$(for d in "${found[@]}"; do basename "$d"; done | paste -sd, -)
  set_args+=(--set "$name logs=$names")
done
mkdir -p "$out" "$work"
rm -rf "$work/runs"
python3 scripts/accuracy_report.py prepare --out "$work" "${scenes[@]}"

# Starts hivt-server with predictor $1 on free loopback ports; sets $listen and $server_pid.
start_server() {
  local log="$work/server-$1.log"
  "$bin/server/hivt-server" --predictor "$1" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 \
    2>"$log" &
  server_pid=$!
  listen=""
  for _ in $(seq 1 600); do
    if line=$(grep -m1 'server_started' "$log" 2>/dev/null); then
      listen=$(sed -E 's/.*listen=([^ ]+).*/\1/' <<<"$line")
      break
    fi
    kill -0 "$server_pid" 2>/dev/null || { cat "$log"; exit 1; }
    sleep 0.1
  done
  [ -n "$listen" ] || { echo "server did not start"; cat "$log"; exit 1; }
}
stop_server() { kill -TERM "$server_pid"; wait "$server_pid" || true; }
trap 'kill -TERM ${server_pid:-0} 2>/dev/null || true' EXIT

# eval RUN SOURCE: every agent copy (one request each; OSM only where a region covers the scene)
# and, for the per-class and per-horizon CSV and the chart, every whole scene.
eval_run() {
  local run=$1 source=$2 scene agent
  mkdir -p "$work/scenes-$run"
  while IFS=, read -r scene osm agent; do
    [ "$source" = osm ] && [ "$osm" = 0 ] && continue
    mkdir -p "$work/runs/$run/$scene"
    "$bin/client/hivt-client" eval --target "$listen" --timeout 120 \
      --scenes "$work/agents/$scene/$agent" --map-source "$source" \
      --csv "$work/runs/$run/$scene/$agent.csv" >/dev/null
    [ -e "$work/scenes-$run/$scene" ] || ln -s "$(realpath "$work/scenes/$scene")" "$work/scenes-$run/"
  done < <(python3 -c 'import csv,sys
for r in csv.DictReader(open(sys.argv[1])): print(r["scene"], r["osm"], r["agent"], sep=",")' \
             "$work/manifest.csv")
  "$bin/client/hivt-client" eval --target "$listen" --timeout 120 --scenes "$work/scenes-$run" \
    --map-source "$source" --csv "$out/$run.csv" --label "$run" >/dev/null
  rm -rf "$work/scenes-$run"
}

start_server hivt
for source in hd osm none; do eval_run "hivt64-$source" "$source"; done
stop_server
start_server constant_velocity
eval_run constant-velocity hd
stop_server
python3 scripts/accuracy_report.py report --work "$work" --cards models --split-by-cards \
  --md "$out/accuracy.md" --csv "$out/accuracy.csv" "${set_args[@]}"
"$bin/client/hivt-client" chart --svg "$out/accuracy.svg" --csv "$out/hivt64-hd.csv" \
  "$out/hivt64-osm.csv" "$out/hivt64-none.csv" "$out/constant-velocity.csv"
echo "wrote $out/accuracy.md"
