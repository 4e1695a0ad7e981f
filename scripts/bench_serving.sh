#!/usr/bin/env bash
# Serving benchmark for docs/performance.md ("Serving and batching"): starts hivt-server with
# batching on and off, sweeps an open-loop (Poisson) offered load and a closed-loop concurrency
# with `hivt-client bench` over the bundled real scenes, appends every run to one CSV and plots
# p99 latency against offered load.
#
#   scripts/bench_serving.sh [--build DIR] [--out DIR] [--config BASE.yaml] [--rates "..."]
#                            [--concurrency "..."] [--duration S] [--label-prefix NAME]
#                            [--predict all|scored|focal] [--scenes-per-request N]
#                            [--map-source none|hd|osm] [--batch-scenes N] [--batch-delay-ms MS]
#                            [--timeout S]
#
# --config names a server config without a `batching:` section (e.g. one that selects HiVT);
# the script appends the batching section of each setting. Defaults: constant velocity.
set -euo pipefail
cd "$(dirname "$0")/.."

build=build/batch-rel
out=docs/images
base_config=""
rates="250 500 1000 1500 2000 2500 3000 4000"
concurrency="1 4 16 64"
duration=5
prefix=cv
scenes_per_request=1
batch_on_scenes=32
batch_delay_ms=2
timeout_s=1
predict=all
map_source=none
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --config) base_config="$2"; shift 2 ;;
    --rates) rates="$2"; shift 2 ;;
    --concurrency) concurrency="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --label-prefix) prefix="$2"; shift 2 ;;
    --scenes-per-request) scenes_per_request="$2"; shift 2 ;;
    --batch-scenes) batch_on_scenes="$2"; shift 2 ;;
    --batch-delay-ms) batch_delay_ms="$2"; shift 2 ;;
    --timeout) timeout_s="$2"; shift 2 ;;
    --predict) predict="$2"; shift 2 ;;
    --map-source) map_source="$2"; shift 2 ;;
    *) echo "unknown argument: $1" >&2; exit 2 ;;
  esac
done

server="$build/server/hivt-server"
client="$build/client/hivt-client"
for binary in "$server" "$client"; do
  [[ -x "$binary" ]] || { echo "missing $binary: build it (cmake -B $build ... && ninja -C $build hivt-server hivt-client)" >&2; exit 1; }
done
mkdir -p "$out"
csv="$out/serving_${prefix}.csv"
rm -f "$csv"
work=$(mktemp -d)
# The config is written beside the base config so that its relative paths still resolve.
config_dir="$work"
[[ -n "$base_config" ]] && config_dir=$(dirname "$base_config")
trap 'kill "${server_pid:-}" 2>/dev/null || true; rm -rf "$work" "$config_dir"/.bench_serving_*.yaml' EXIT

# start_server NAME MAX_BATCH_SCENES: writes the config, starts the server, sets grpc/metrics.
start_server() {
  local config="$config_dir/.bench_serving_$1.yaml"
  { [[ -n "$base_config" ]] && cat "$base_config"
    printf 'server:\n  listen: "127.0.0.1:0"\n  metrics_listen: "127.0.0.1:0"\n  log_level: info\n'
    printf 'batching:\n  max_batch_scenes: %s\n  max_batch_delay_ms: %s\n' "$2" "$batch_delay_ms"
    printf '  max_queued_scenes: 4096\n  max_queued_agents: 1000000\n'
  } > "$config"
  "$server" --config "$config" 2> "$work/$1.log" &
  server_pid=$!
  for _ in $(seq 600); do
    if grep -q server_started "$work/$1.log"; then break; fi
    sleep 0.1
  done
  grpc=$(grep -o 'listen=[^ ]*' "$work/$1.log" | head -1 | cut -d= -f2)
  metrics=$(grep -o 'metrics=[^ ]*' "$work/$1.log" | head -1 | cut -d= -f2)
  [[ -n "$grpc" ]] || { cat "$work/$1.log" >&2; exit 1; }
  echo "== $1: server on $grpc (metrics $metrics), max_batch_scenes=$2" >&2
}

stop_server() {
  kill -TERM "$server_pid"
  wait "$server_pid" || true
  server_pid=""
}

bench() {  # bench LABEL ARGS...
  local label="$1"; shift
  "$client" bench --target "$grpc" --metrics "$metrics" --scenes data/scenes \
    --scenes-per-request "$scenes_per_request" --duration "$duration" --warmup 1 \
    --timeout "$timeout_s" --predict "$predict" --map-source "$map_source" --requests 100000000 --csv "$csv" --label "$label" --no-progress "$@"
}

for setting in on off; do
  if [[ $setting == on ]]; then max_scenes=$batch_on_scenes; else max_scenes=1; fi
  start_server "batching_$setting" "$max_scenes"
  for c in $concurrency; do
    bench "${prefix}_batching_${setting}_closed" --mode closed --concurrency "$c"
  done
  for r in $rates; do
    bench "${prefix}_batching_${setting}_open" --mode open --rate "$r" --arrival poisson
  done
  stop_server
done

/usr/bin/python3 scripts/plot_serving.py "$csv" "$out/serving_${prefix}.png" \
  --title "hivt-server, $prefix, $(nproc --all) cores (client on the same machine)"
echo "wrote $csv and $out/serving_${prefix}.png" >&2
