# Predictor section for scripts/bench_serving.sh --config: HiVT-64 in the Argoverse 2 shape (50
# history / 60 future steps) with untrained weights made from the HiVT-64 fixture, for timing
# only (responses say model_trained=false). Make the weights first:
#   /usr/bin/python3 bench/model/resize_hivt_steps.py \
#       --weights ../shared/fixtures/hivt/a_hivt64_av1_single/weights.pt \
#       --historical-steps 50 --future-steps 60 --out build/hivt64_av2_timing.pt
# Relative paths resolve against this file's directory.
predictor:
  kind: hivt
  name: hivt-64-av2-timing
  weights: "../../build/hivt64_av2_timing.pt"
  trained: false
  map_radius_m: 100
  model:
    embed_dim: 64
