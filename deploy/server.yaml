# hivt-server configuration: every key with its default and its meaning, as
# `hivt-server --print-config` prints the defaults (tests/server/server_config_test.cc keeps the
# two the same; the bundled models and OSM extracts are named relative to this file). Absent keys
# keep their defaults; unknown keys are errors. Relative paths resolve against this file's
# directory. Flags override: --listen, --metrics-listen, --log-level, --predictor. Print the
# effective config with `hivt-server --config deploy/server.yaml --print-config`. The predictor
# keys that described a model in the config (weights, name, model.*, radii) still load, each with
# a deprecation logged at start (docs/model-card.md).
server:
  listen: "127.0.0.1:50051"          # gRPC HOST:PORT; port 0 picks a free port (logged)
  metrics_listen: "127.0.0.1:9464"   # Prometheus /metrics HOST:PORT; port 0 picks a free port
  drain_timeout_s: 10                # on SIGTERM/SIGINT: finish in-flight work for this long
  max_message_bytes: 16777216        # request and response size limit (inline maps are MBs)
  max_concurrent_streams: 256        # HTTP/2 streams per connection; more wait in the client
  log_level: info                    # trace, debug, info, warn, error
  tls:
    # plaintext, tls or mtls (clients need a certificate signed by client_ca_file). Left out, the
    # port is plaintext and must listen on a loopback address: never exposed by omission.
    mode: plaintext
    cert_file: ""                    # tls, mtls: PEM certificate chain of the server
    key_file: ""                     # tls, mtls: its PEM private key
    client_ca_file: ""               # mtls: PEM CAs the client certificates must chain to
limits:
  # The answer must fit server.max_message_bytes: a forecast agent costs 6 modes x 60 points x 38 B
  # = 13.7 kB, the largest bundled scene (94 agents, all 79 forecastable forecast) answers 1.09 MB,
  # and 16 MiB / 1.09 MB = 15.4. Larger answers are refused up front with their size.
  max_scenes_per_request: 15         # more gives INVALID_ARGUMENT naming the limit
  max_agents_per_scene: 256          # more gives INVALID_ARGUMENT naming the limit
  max_lane_segments_per_scene: 16384 # lane segments in the receptive field; more: INVALID_ARGUMENT
batching:                            # one dynamic batcher per model and device
  max_batch_scenes: 16               # scenes per forward pass; 1 turns batching off
  max_batch_agents: 4096             # agents (model nodes) per forward; a larger scene runs alone
  max_batch_lane_segments: 65536     # lane segments (map vectors) per forward
  max_batch_delay_ms: 2              # how long the oldest queued scene waits for company
  fairness_window_ms: 1000           # EDF, but served as if due at most this long after queueing
  max_queued_scenes: 512             # admitted, unanswered scenes; beyond: RESOURCE_EXHAUSTED
  max_queued_agents: 65536           # the same bound in agents (memory); retry-after-ms trailer
  max_queued_mb: 512                 # the same bound in MiB of queued input (inline maps included)
  workers: 1                         # batches running at once per model and device
  prepare_threads: 2                 # CPU threads for map lookup and features (Prepare)
  intra_op_threads: 0                # libtorch threads per worker; 0: cores / workers
predictor:
  kind: hivt                         # hivt, or constant_velocity (map-free baseline; --predictor)
  models:
    # model directories (card.json + weights.pt, docs/model-card.md) per map source a scene ends up
    # with; osm, none or lanelet2 left out: the hd model serves those scenes
    hd: "../models/hivt64-hd"        # HD map lanes; required for kind hivt
    osm: "../models/hivt64-osm"      # OpenStreetMap lanes
    none: "../models/hivt64-nomap"   # no map
  device: cpu                        # cpu, cuda or cuda:N (CUDA needs a CUDA libtorch)
  # fallback: next rung (HD, Lanelet2, OSM, none), flagged; fail: FAILED_PRECONDITION
  on_missing_map: fallback
  # failed forward: constant_velocity (flagged) or fail (INTERNAL)
  on_model_failure: constant_velocity
maps:
  hd_map_dir: ""                     # preload every log_map_archive_*.json here (by log id)
  # parsed HD maps, inline ones with their JSON; inline maps LRU-evicted beyond
  hd_memory_budget_mb: 256
  osm:                               # OpenStreetMap regions for map source OSM (and AUTO)
    # region -> file (.osm, .osm.bz2, .osm.pbf), or {file, frame: {utm_zone, origin_lat,
    # origin_lon}} outside the AV2 cities; the defaults are the bundled extracts of data/osm; a
    # mapping replaces them, {} serves none
    regions:
      ATX: "../data/osm/austin_downtown_2020-03.osm.pbf"
      MIA: "../data/osm/mia_edgewater.navmap.osm"
      PIT: "../data/osm/pit_bloomfield.navmap.osm"
      liechtenstein:
        file: "../data/osm/liechtenstein-2024-03-04.osm.pbf"
        frame: {utm_zone: 32, origin_lat: 47.141, origin_lon: 9.521}
    memory_budget_mb: 1024           # loaded regions; least recently used evicted beyond
    preload: false                   # true: load every region at start (in the background)
    reload_on_change: true           # a changed file is reloaded; requests keep their version
    max_waiters: 1                   # prepare threads that may wait for a load; others: "loading"
    while_loading: wait              # wait (until the request's deadline), unavailable, fallback
  lanelet2:
    # Lanelet2 maps (map source LANELET2 and AUTO), inline and preloaded
    # preloaded maps: name -> {file: FILE.osm, region: REGION}, built in that OSM region's (or AV2
    # city's) frame; none by default
    maps: {}
    # comma-separated lanelet subtypes that become lanes; others are dropped
    lane_subtypes: road,highway,road_shoulder,bus_lane,bicycle_lane,emergency_lane,play_street,exit
    # a longer lanelet is cut into pieces no longer, as AV2 lane segments are
    max_piece_length_m: 90
    # a changed preloaded file is reloaded; requests keep their version
    reload_on_change: true
sessions:                            # planner sessions (StreamForecasts, docs/api.md section 5)
  max_sessions: 64                   # open StreamForecasts sessions; more: RESOURCE_EXHAUSTED
  # live tracks per session; a frame that would pass it is refused
  max_tracks: 256
  max_replay_frames: 100             # frames an open may replay after a reconnect
  max_session_mb: 64                 # a session's map, histories and modes; more ends it
  frame_deadline_ms: 100             # a frame's answer is due this long after its receipt
  idle_timeout_s: 30                 # a session without a frame for this long ends UNAVAILABLE
  track_timeout_ms: 1000             # a track not seen for this long ends
  max_interpolation_gap_ms: 300      # longer gaps between observations leave invalid steps
  # a track moving faster restarts its history (trackers reuse ids)
  max_speed_mps: 100
  # mean distance within which a mode keeps its id from the previous frame
  mode_match_threshold_m: 2
