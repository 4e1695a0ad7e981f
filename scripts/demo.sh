#!/usr/bin/env bash
# The README's demo: installs dependencies, builds the release preset, starts hivt-server on
# free loopback ports with the embedded defaults, forecasts a bundled real Argoverse 2 scene
# (table + SVG) and a synthetic scene in Vaduz sent in WGS84, evaluates every bundled scene,
# shows /metrics, forecasts a scene on its HD map converted to Lanelet2, draws a Lanelet2 map and
# stops the server.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/install-deps.sh
export CCACHE_BASEDIR="$PWD"
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target hivt-server hivt-client hivt-map \
  hivt-inspect

bin=build/release
out=build/demo
mkdir -p "$out"
log="$out/server.log"
"$bin/server/hivt-server" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 2>"$log" &
server_pid=$!
trap 'kill -TERM $server_pid 2>/dev/null || true; wait $server_pid 2>/dev/null || true' EXIT

listen="" metrics=""
for _ in $(seq 1 100); do
  if line=$(grep -m1 'server_started' "$log" 2>/dev/null); then
    listen=$(sed -E 's/.*listen=([^ ]+).*/\1/' <<<"$line")
    metrics=$(sed -E 's/.*metrics=([^ ]+).*/\1/' <<<"$line")
    break
  fi
  kill -0 $server_pid 2>/dev/null || { cat "$log"; exit 1; }
  sleep 0.1
done
[ -n "$listen" ] || { echo "server did not start"; cat "$log"; exit 1; }
for _ in $(seq 1 50); do
  "$bin/client/hivt-client" health --target "$listen" --timeout 1 >/dev/null 2>&1 && break
  sleep 0.1
done
echo "== hivt-server on $listen, metrics on $metrics"
"$bin/client/hivt-client" health --target "$listen"
"$bin/client/hivt-client" info --target "$listen"

scene=data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151
echo "== predict $scene"
"$bin/client/hivt-client" predict --target "$listen" --scene "$scene/scenario.csv" \
  --map "$(ls "$scene"/log_map_archive_*.json | head -1)" --svg "$out/forecast.svg" --modes 3 \
  | sed -n 1,40p
echo "== map regions: the AV2 cities' OSM extracts and the whole of Liechtenstein"
"$bin/client/hivt-client" regions --target "$listen"
vaduz=data/synthetic/liechtenstein/vaduz_000042
echo "== predict $vaduz (synthetic traffic in Vaduz) sent in WGS84: the server finds its region"
"$bin/client/hivt-client" predict --target "$listen" --scene "$vaduz/scenario.csv" --frame wgs84 \
  --map-source osm --modes 3 --svg "$out/vaduz.svg" | sed -n 1,12p
echo "== eval data/scenes"
"$bin/client/hivt-client" eval --target "$listen" --scenes data/scenes
echo "== a planner session: $scene frame by frame at 10 Hz"
"$bin/client/hivt-client" replay --target "$listen" --scene "$scene/scenario.csv" --rate 10 \
  --deadline-ms 100
echo "== /metrics (hivt_ series)"
curl -sf "http://$metrics/metrics" | grep -E '^hivt_(requests_total|request_duration_seconds_count|request_scenes_count|session_frames_total)' | grep -v ' 0$'
pit=data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000
echo "== predict $pit on its HD map converted to Lanelet2 (hivt-map lanelet2 --from-av2)"
"$bin/tools/map/hivt-map" lanelet2 --from-av2 "$(ls "$pit"/log_map_archive_*.json | head -1)" \
  --city PIT --out "$out/pit_lanelet2.osm"
"$bin/client/hivt-client" predict --target "$listen" --scene "$pit/scenario.csv" \
  --map-source lanelet2 --lanelet2-map "$out/pit_lanelet2.osm" --modes 3 | grep -E '^(model|scene) '
echo "== a Lanelet2 map as the server reads it: data/lanelet2/karlsruhe_mapping_example.osm"
"$bin/tools/inspect/hivt-inspect" lanelet2 --map data/lanelet2/karlsruhe_mapping_example.osm \
  --out "$out/karlsruhe"
echo "== pictures: $out/forecast.svg, $out/vaduz.svg, $out/karlsruhe/map.svg"
