#!/usr/bin/env bash
# The accuracy report of docs/accuracy.md: the trained HiVT-64 weights of models/ with map source
# HD, OSM and none, and constant velocity, on the held-out real scenes (models/split-real-heldout
# .txt, under HIVT_SHARED_DIR; without it, the four bundled scenes of data/scenes). Writes one
# CSV per run and the chart to OUT (default docs/accuracy).
#   scripts/eval-accuracy.sh [OUT]
set -euo pipefail
cd "$(dirname "$0")/.."
shared=${HIVT_SHARED_DIR:-../shared}
out=${1:-docs/accuracy}
work=build/accuracy

scripts/install-deps.sh
export CCACHE_BASEDIR="$PWD"
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target hivt-server hivt-client
bin=build/release

rm -rf "$work/scenes"
mkdir -p "$work/scenes" "$out"
if [ -d "$shared/data" ]; then
  while read -r scene; do
    ln -s "$(realpath "$shared/$scene")" "$work/scenes/$(basename "$scene")"
  done < <(grep -v '^\s*#' models/split-real-heldout.txt | grep -v '^\s*$')
else
  echo "eval-accuracy: $shared not found; evaluating the bundled scenes only" >&2
  for scene in data/scenes/*/; do ln -s "$(realpath "$scene")" "$work/scenes/"; done
fi

# Starts hivt-server with predictor $1 on free ports; sets $listen and $server_pid.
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

start_server hivt
for source in hd osm none; do
  "$bin/client/hivt-client" eval --target "$listen" --timeout 120 --scenes "$work/scenes" \
    --map-source "$source" --csv "$out/hivt64-$source.csv" --label "HiVT-64 $source"
done
stop_server
start_server constant_velocity
"$bin/client/hivt-client" eval --target "$listen" --timeout 120 --scenes "$work/scenes" \
  --map-source hd --csv "$out/constant-velocity.csv" --label "constant velocity"
stop_server
"$bin/client/hivt-client" chart --svg "$out/accuracy.svg" --csv "$out/hivt64-hd.csv" \
  "$out/hivt64-osm.csv" "$out/hivt64-none.csv" "$out/constant-velocity.csv"
