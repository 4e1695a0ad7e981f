# hivt-server with the trained HiVT-64 weights of models/ (class input, one set per map source
# used) and the bundled OSM regions. Relative paths resolve against this file's directory.
#   hivt-server --config deploy/hivt-trained.yaml
predictor:
  kind: hivt
  name: hivt-64-av2-small
  version: "1"
  weights: ../models/hivt64-hd/weights.pt
  osm_weights: ../models/hivt64-osm/weights.pt
  no_map_weights: ../models/hivt64-nomap/weights.pt
  trained: true
  map_radius_m: 100
  osm_map_radius_m: 125              # the OSM weights learned the wider field
  model:
    embed_dim: 64
    class_input: true
maps:
  osm:
    regions:
      ATX: ../data/osm/austin_downtown_2020-03.osm.pbf
      MIA: ../data/osm/mia_edgewater.navmap.osm
      PIT: ../data/osm/pit_bloomfield.navmap.osm
