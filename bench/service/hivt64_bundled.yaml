# Predictor section for scripts/bench_serving.sh --config: the bundled, trained HiVT-64 models
# of the embedded defaults (models/hivt64-*), so that a sweep measures what the server ships.
predictor:
  kind: hivt
