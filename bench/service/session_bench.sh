#!/usr/bin/env bash
# Planner-session benchmark for docs/performance.md ("Planner sessions at 10 Hz"): for each run a
# fresh release hivt-server (embedded defaults: HiVT-64 with the bundled HD maps) and
# `hivt-client replay` over the bundled scenes (58-118 tracks, their HD maps sent once per
# session), on the same cores. Runs: one session, two sessions, and the same frames as unary
# Predict calls. Each prints the replay summary; the server's own per-stage means come from its
# /metrics after the run (hivt_session_stage_duration_seconds, hivt_stage_duration_seconds).
#
#   bench/service/session_bench.sh [--build DIR] [--out DIR] [--frames N] [--rate HZ]
#                                  [--deadline-ms MS] [--predict all|scored|focal]
#                                  [--runs "session1 session2 unary1"]
set -euo pipefail
cd "$(dirname "$0")/../.."

build=build/release
out=build/session-bench
frames=1000
rate=10
deadline_ms=100
predict=scored
runs="session1 session2 unary1"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --frames) frames="$2"; shift 2 ;;
    --rate) rate="$2"; shift 2 ;;
    --deadline-ms) deadline_ms="$2"; shift 2 ;;
    --predict) predict="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    *) echo "unknown argument: $1" >&2; exit 2 ;;
  esac
done

server="$build/server/hivt-server"
client="$build/client/hivt-client"
for binary in "$server" "$client"; do
  [[ -x "$binary" ]] || { echo "missing $binary: cmake --build --preset release --target hivt-server hivt-client" >&2; exit 1; }
done
mkdir -p "$out"
scenes=()
for dir in data/scenes/*/; do scenes+=(--scene "$dir/scenario.csv"); done
# The same BLAS and intra-op threads for every run (the server picks cores / workers).
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1

free_port() {
  /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# Mean seconds per observation of each label value of a histogram in a /metrics text.
histogram_means() {
  local metric="$1" label="$2" text="$3"
  awk -v metric="$metric" -v label="$label" '
    $1 ~ "^"metric"_(sum|count)\\{" {
      match($1, label"=\"[^\"]*\""); value = substr($1, RSTART + length(label) + 2, RLENGTH - length(label) - 3)
      if ($1 ~ "_sum\\{") sum[value] = $2; else count[value] = $2
    }
    END { for (v in count) if (count[v] > 0) printf "  %-10s %8.3f ms  (%d)\n", v, 1000 * sum[v] / count[v], count[v] }
  ' <<<"$text" | sort
}

for run in $runs; do
  port=$(free_port)
  metrics_port=$(free_port)
  log="$out/$run.server.log"
  "$server" --listen "127.0.0.1:$port" --metrics-listen "127.0.0.1:$metrics_port" \
    --log-level warn >"$log" 2>&1 &
  pid=$!
  for _ in $(seq 1 120); do
    "$client" health --target "127.0.0.1:$port" --timeout 1 >/dev/null 2>&1 && break
    sleep 0.5
  done
  args=(replay --target "127.0.0.1:$port" "${scenes[@]}" --rate "$rate" --deadline-ms "$deadline_ms"
        --frames "$frames" --predict "$predict")
  case "$run" in
    session1) ;;
    session2) args+=(--sessions 2) ;;
    unary1) args+=(--unary) ;;
    *) echo "unknown run: $run" >&2; kill "$pid"; exit 2 ;;
  esac
  echo "== $run: hivt-client ${args[*]}"
  "$client" "${args[@]}" --json >"$out/$run.json"
  text=$(curl -sf "http://127.0.0.1:$metrics_port/metrics")
  kill -TERM "$pid"; wait "$pid" || true
  /usr/bin/python3 - "$out/$run.json" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
f, l = r["frames"], r["latency_ms"]
print(f"frames sent {f['sent']} answered {f['answered_pct']:.1f} % in time {f['in_time_pct']:.1f} % "
      f"skipped {f['skipped']} misses {f['deadline_misses']} refused {f['refused']}")
print(f"latency ms p50 {l['p50']:.1f} p90 {l['p90']:.1f} p99 {l['p99']:.1f} max {l['max']:.1f}")
for stage in r["stages_ms"]:
    s = stage["stats"]
    print(f"  {stage['stage']:<13} mean {s['mean']:8.3f} ms  p50 {s['p50']:8.3f}  p99 {s['p99']:8.3f}")
EOF
  echo "server, mean per frame (sessions) or per scene (Predict):"
  histogram_means hivt_session_stage_duration_seconds stage "$text"
  histogram_means hivt_stage_duration_seconds stage "$text"
done
