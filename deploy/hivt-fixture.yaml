# hivt-server serving HiVT-128 with the official-format fixture weights of ../shared (random,
# untrained: responses say model_trained=false) and the bundled OpenStreetMap extracts.
# Relative paths resolve against this file's directory. Needs the shared fixtures checkout:
# models/hivt128-fixture links the fixture's card (tests/fixtures/cards) and its shared weights.
predictor:
  kind: hivt
  models:
    hd: models/hivt128-fixture  # left out, osm and none: this model serves every map source
maps:
  hd_map_dir: "../data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151"
  osm:
    regions:
      ATX: "../data/osm/austin_downtown_2020-03.osm.pbf"
      MIA: "../data/osm/mia_edgewater.navmap.osm"
      PIT: "../data/osm/pit_bloomfield.navmap.osm"
    preload: true
