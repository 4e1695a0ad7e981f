#!/usr/bin/env bash
# Trains the default weights of models/ (HiVT-64 with class input for map source hd, osm, none):
#   scripts/train-defaults.sh data            draws the synthetic scenes (once; kept when present)
#   scripts/train-defaults.sh run hd|osm|none trains one model; rerun to resume from its checkpoint
#   scripts/train-defaults.sh export          copies each run's latest weights and card to models/
# Training scenes: synthetic traffic on the real HD maps and OSM regions (hivt-synth-traffic) plus
# the real training split below, repeated so that real agents weigh in. Validation: the held-out
# real scenes only. Needs the shared data (HIVT_SHARED_DIR, default ../shared).
set -euo pipefail
cd "$(dirname "$0")/.."
shared=${HIVT_SHARED_DIR:-../shared}
work=${HIVT_TRAIN_DIR:-build/train-defaults}

# The real split (models/split-real-*.txt, paths under the shared directory): the held-out set
# contains the four bundled scenes of data/scenes (the demo's evaluation).
read_split() { grep -v '^\s*#' "models/split-real-$1.txt" | grep -v '^\s*$' | sed "s|^|$shared/|"; }
mapfile -t real_train < <(read_split train)
mapfile -t real_heldout < <(read_split heldout)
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
  # One HD map per log: the held-out scenes' maps are the training scenes' (same logs).
  for dir in "${real_heldout[@]:0:4}"; do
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
  # The receptive field of the paper's best configurations: 100 m for HD, 125 m for OSM (the
  # server's predictor.osm_map_radius_m).
  local osm_flags=() radius=100
  if [ "$source" = osm ]; then
    for region in "${osm_regions[@]}"; do osm_flags+=(--osm "$region"); done
    radius=125
  fi
  local resume=()
  [ -e "$out/last/trainer.json" ] && resume=(--resume)
  "$bin/tools/train/hivt-train" --map-source "$source" "${osm_flags[@]}" \
    --train "${train[@]}" --val "${real_heldout[@]}" --out "$out" "${resume[@]}" \
    --embed-dim 64 --map-radius "$radius" --epochs 60 --cosine-epochs 60 --max-steps-per-epoch 200 --batch-size 8 \
    --lr 1e-3 --location-loss l1 --weight-decay 1e-4 --clip-grad-norm 5 --select-by vehicles \
    --seed 2022 \
    --threads "${HIVT_TRAIN_THREADS:-1}"
}

# The latest checkpoint of each run (not the best epoch: the held-out scenes that would pick it
# are the ones the numbers are reported on) with its card, into models/.
export_models() {
  for source in hd osm none; do
    local run="$work/runs/$source" dir="models/hivt64-${source/none/nomap}"
    [ -e "$run/last/weights.pt" ] || { echo "no checkpoint in $run" >&2; exit 1; }
    mkdir -p "$dir"
    cp "$run/last/weights.pt" "$dir/weights.pt"
    cp "$run/card.json" "$dir/card.json"
    cp "$run/metrics.csv" "$dir/metrics.csv"
  done
}

case "${1:-}" in
  data) build; draw_data ;;
  run) build; run_model "${2:-}" ;;
  export) export_models ;;
  *) echo "usage: $0 data | run hd|osm|none | export" >&2; exit 2 ;;
esac
