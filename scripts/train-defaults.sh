#!/usr/bin/env bash
# Trains the default weights of models/ (HiVT-64 with class input for map source hd, osm, none):
#   scripts/train-defaults.sh data            draws the synthetic scenes (once; kept when present)
#   scripts/train-defaults.sh run hd|osm|none trains one model; rerun to resume from its checkpoint
# Training scenes: synthetic traffic on the real HD maps and OSM regions (hivt-synth-traffic) plus
# the real training split below, repeated so that real agents weigh in. Validation: the held-out
# real scenes only. Needs the shared data (HIVT_SHARED_DIR, default ../shared).
set -euo pipefail
cd "$(dirname "$0")/.."
shared=${HIVT_SHARED_DIR:-../shared}
work=${HIVT_TRAIN_DIR:-build/train-defaults}
sensor="$shared/data/av2_sensor"

# The real split, by 11 s window: every window of each log is either here or there. The held-out
# set contains the four bundled scenes of data/scenes (the demo's evaluation).
real_train=(
  "$sensor/3b3570b4-7b0b-3268-a571-b0889dbf40b6_s010" "$sensor/3b3570b4-7b0b-3268-a571-b0889dbf40b6_s030"
  "$sensor/3b3570b4-7b0b-3268-a571-b0889dbf40b6_s040" "$sensor/3bffdcff-c3a7-38b6-a0f2-64196d130958_s010"
  "$sensor/7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s010" "$sensor/7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s030"
  "$sensor/7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s040")
real_heldout=(
  "$shared/data/av2/0a1e6f0a-1817-4a98-b02e-db8c9327d151"
  "$sensor/3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000" "$sensor/3b3570b4-7b0b-3268-a571-b0889dbf40b6_s020"
  "$sensor/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000" "$sensor/3bffdcff-c3a7-38b6-a0f2-64196d130958_s020"
  "$sensor/7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s000" "$sensor/7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s020")
real_repeats=10
osm_regions=(ATX=data/osm/austin_downtown_2020-03.osm.pbf MIA=data/osm/mia_edgewater.navmap.osm
             PIT=data/osm/pit_bloomfield.navmap.osm)
hd_scenes_per_map=600
osm_scenes_per_region=300

bin=build/release
build() {
  scripts/install-deps.sh
  export CCACHE_BASEDIR="$PWD"
  cmake --preset release >/dev/null
  cmake --build --preset release -j "$(nproc)" --target hivt-train hivt-synth-traffic
}

draw_data() {
  local seed=1
  for dir in "$shared/data/av2/0a1e6f0a-1817-4a98-b02e-db8c9327d151" "${real_train[0]}" \
             "${real_train[3]}" "${real_train[4]}"; do
    local log city
    log=$(basename "$dir" | cut -c1-8)
    case "$log" in 0a1e6f0a) city=ATX ;; 3b3570b4) city=MIA ;; *) city=PIT ;; esac
    if [ ! -e "$work/synthetic/hd/$log.done" ]; then
      "$bin/tools/synth/hivt-synth-traffic" --hd-map "$(ls "$dir"/log_map_archive_*.json)" \
        --city "$city" --out "$work/synthetic/hd" --prefix "hd_$log" \
        --scenes "$hd_scenes_per_map" --seed "$seed"
      touch "$work/synthetic/hd/$log.done"
    fi
    seed=$((seed + 1))
  done
  for region in "${osm_regions[@]}"; do
    local city=${region%%=*} file=${region#*=}
    if [ ! -e "$work/synthetic/osm/$city.done" ]; then
      "$bin/tools/synth/hivt-synth-traffic" --osm "$file" --city "$city" \
        --out "$work/synthetic/osm" --prefix "osm_$city" --scenes "$osm_scenes_per_region" \
        --seed "$seed"
      touch "$work/synthetic/osm/$city.done"
    fi
    seed=$((seed + 1))
  done
}

run_model() {
  local source=$1
  local out="$work/runs/$source"
  local train=()
  for _ in $(seq "$real_repeats"); do train+=("${real_train[@]}"); done
  case "$source" in
    hd) train+=("$work/synthetic/hd") ;;
    osm | none) train+=("$work/synthetic/hd" "$work/synthetic/osm") ;;
    *) echo "usage: $0 run hd|osm|none" >&2; exit 2 ;;
  esac
  local osm_flags=()
  [ "$source" = osm ] && for region in "${osm_regions[@]}"; do osm_flags+=(--osm "$region"); done
  local resume=()
  [ -e "$out/last/trainer.json" ] && resume=(--resume)
  "$bin/tools/train/hivt-train" --map-source "$source" "${osm_flags[@]}" \
    --train "${train[@]}" --val "${real_heldout[@]}" --out "$out" "${resume[@]}" \
    --embed-dim 64 --map-radius 100 --epochs 60 --cosine-epochs 60 --max-steps-per-epoch 200 --batch-size 8 \
    --lr 5e-4 --weight-decay 1e-4 --clip-grad-norm 5 --select-by vehicles --seed 2022 \
    --threads "${HIVT_TRAIN_THREADS:-1}"
}

case "${1:-}" in
  data) build; draw_data ;;
  run) build; run_model "${2:-}" ;;
  *) echo "usage: $0 data | run hd|osm|none" >&2; exit 2 ;;
esac
