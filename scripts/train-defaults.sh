#!/usr/bin/env bash
# Trains the default weights of models/ (HiVT-64 with class input for map source hd, osm, none):
#   scripts/train-defaults.sh data            draws the synthetic scenes (once; kept when present)
#   scripts/train-defaults.sh run hd|osm|none trains one model; rerun to resume from its checkpoint
#   scripts/train-defaults.sh export          copies each run's best weights (by the validation
#                                             logs) and card to models/
# Training scenes: synthetic traffic (hivt-synth-traffic) on the HD maps of the training logs and
# on OSM regions away from the validation and test logs, plus every window of the training logs,
# repeated so that real agents weigh in. Validation: the validation logs (they choose the best
# weights). Test: never read here; hivt-train only checks that no log is in two splits. The
# split is by log (models/split-{train,validation,test}.txt, scripts/splits.py). Needs the shared
# data (HIVT_SHARED_DIR, default ../shared).
set -euo pipefail
cd "$(dirname "$0")/.."
shared=${HIVT_SHARED_DIR:-../shared}
work=${HIVT_TRAIN_DIR:-build/train-defaults}

python3 scripts/splits.py check  # exit 2 naming a log in two splits
split_scenes() { python3 scripts/splits.py scenes "$@" --shared "$shared"; }
mapfile -t real_train < <(split_scenes train)
mapfile -t train_maps < <(split_scenes train --first-window)  # one HD map per training log
mapfile -t real_test < <(split_scenes test)
real_repeats=10
# OSM regions holding none of the validation and test logs' streets: austin_downtown (the Austin
# test scenario) and mia_edgewater (the Miami test log) stay out.
osm_regions=(PIT=data/osm/pit_bloomfield.navmap.osm)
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
  # One HD map per training log; each scene's meta.json names the log whose map it was drawn on.
  for dir in "${train_maps[@]}"; do
    local log short
    log=$(python3 scripts/splits.py log "$dir")
    short=${log:0:8}
    if [ ! -e "$work/synthetic/hd/$short.done" ]; then
      "$bin/tools/synth/hivt-synth-traffic" --hd-map "$(ls "$dir"/log_map_archive_*.json)" \
        --out "$work/synthetic/hd" --prefix "hd_$short" \
        --scenes "$hd_scenes_per_map" --seed "$seed"
      for scene in "$work/synthetic/hd/hd_${short}_"*/; do
        printf '{"log": "%s", "drawn_on": "HD map of %s"}\n' "$log" "$log" >"$scene/meta.json"
      done
      touch "$work/synthetic/hd/$short.done"
    fi
    seed=$((seed + 1))
  done
  # The validation scenes as hivt-train reads them (nuScenes: scenario_as_pit.csv).
  mapfile -t val_scenes < <(split_scenes validation)
  python3 scripts/accuracy_report.py prepare --scenes-only --out "$work/validation" \
    "${val_scenes[@]}"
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
  # model card records it as model.map_radius, which the server preprocesses with).
  local osm_flags=() radius=100
  if [ "$source" = osm ]; then
    for region in "${osm_regions[@]}"; do osm_flags+=(--osm "$region"); done
    radius=125
  fi
  local resume=()
  [ -e "$out/last/trainer.json" ] && resume=(--resume)
  "$bin/tools/train/hivt-train" --map-source "$source" "${osm_flags[@]}" \
    --train "${train[@]}" --val "$work/validation/scenes" --test "${real_test[@]}" \
    --out "$out" "${resume[@]}" \
    --embed-dim 64 --map-radius "$radius" --epochs 60 --cosine-epochs 60 --max-steps-per-epoch 200 --batch-size 8 \
    --lr 1e-3 --location-loss l1 --weight-decay 1e-4 --clip-grad-norm 5 --select-by vehicles \
    --seed 2022 --name "hivt64-${source/none/nomap}" --commit "$(git rev-parse --short HEAD)" \
    --threads "${HIVT_TRAIN_THREADS:-1}"
}

# The best checkpoint of each run (chosen on the validation logs; the latest where a run has no
# validation scene: OSM, whose validation logs no OSM region covers) with its card, into models/.
export_models() {
  for source in hd osm none; do
    local run="$work/runs/$source" dir="models/hivt64-${source/none/nomap}" weights
    weights="$run/best_weights.pt"
    [ -e "$weights" ] || weights="$run/last/weights.pt"
    [ -e "$weights" ] || { echo "no checkpoint in $run" >&2; exit 1; }
    mkdir -p "$dir"
    cp "$weights" "$dir/weights.pt"
    cp "$run/card.json" "$dir/card.json"
    cp "$run/metrics.csv" "$dir/metrics.csv"
    # The card names the digest of the weights exported (the latest ones where no best exists).
    /usr/bin/python3 - "$dir" <<'PY'
import hashlib, json, pathlib, sys
d = pathlib.Path(sys.argv[1])
card = json.loads((d / "card.json").read_text())
card["weights"] = {"file": "weights.pt",
                   "sha256": hashlib.sha256((d / "weights.pt").read_bytes()).hexdigest()}
(d / "card.json").write_text(json.dumps(card, indent=2) + "\n")
PY
  done
}

case "${1:-}" in
  data) build; draw_data ;;
  run) build; run_model "${2:-}" ;;
  export) export_models ;;
  *) echo "usage: $0 data | run hd|osm|none | export" >&2; exit 2 ;;
esac
