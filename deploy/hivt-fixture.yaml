# HiVT-128 with the official-format fixture weights from ../shared (random, untrained: the
# responses say model_trained=false). The bundled scenes' HD maps are preloaded by log id.
predictor:
  kind: hivt
  name: hivt-128-untrained
  weights: ../../shared/fixtures/hivt/c_hivt128_av2_single/weights.pt
  trained: false
  map_radius_m: 100
  model:
    embed_dim: 128
maps:
  hd_map_dir: ../data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151
