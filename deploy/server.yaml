# hivt-server configuration: every key with its default. Absent keys keep their defaults;
# unknown keys are errors. Relative paths resolve against this file's directory.
# Flags override: --listen, --metrics-listen, --log-level, --predictor. Print the effective
# config with `hivt-server --config deploy/server.yaml --print-config`.
server:
  listen: "127.0.0.1:50051"          # gRPC HOST:PORT; port 0 picks a free port (logged)
  metrics_listen: "127.0.0.1:9464"   # Prometheus /metrics HOST:PORT; port 0 picks a free port
  drain_timeout_s: 10                # on SIGTERM/SIGINT: finish in-flight work for this long
  max_message_bytes: 16777216        # request and response size limit (inline maps are MBs)
  max_concurrent_streams: 256        # HTTP/2 streams per connection; more wait in the client
  log_level: info                    # trace, debug, info, warn, error
  tls:
    # plaintext, tls or mtls (clients need a certificate signed by client_ca_file). Left out,
    # the port is plaintext and must listen on a loopback address: never exposed by omission.
    mode: plaintext
    cert_file: ""                    # tls, mtls: PEM certificate chain of the server
    key_file: ""                     # tls, mtls: its PEM private key
    client_ca_file: ""               # mtls: PEM CAs the client certificates must chain to
limits:
  # The answer must fit server.max_message_bytes: a forecast agent costs 6 modes x 60 points x
  # 38 B = 13.7 kB, the largest bundled scene (94 agents, all 79 forecastable forecast) answers
  # 1.09 MB, and 16 MiB / 1.09 MB = 15.4. Larger answers are refused up front with their size.
  max_scenes_per_request: 15         # more gives INVALID_ARGUMENT naming the limit
  max_agents_per_scene: 256          # more gives INVALID_ARGUMENT naming the limit
  max_lane_segments_per_scene: 16384 # lane segments in the receptive field (hivt); the same
batching:                          # one dynamic batcher per model and device
  max_batch_scenes: 16               # scenes per forward pass; 1 turns batching off
  max_batch_agents: 4096             # agents (model nodes) per forward; a larger scene runs alone
  max_batch_lane_segments: 65536     # lane segments (map vectors) per forward
  max_batch_delay_ms: 2              # how long the oldest queued scene waits for company
  fairness_window_ms: 1000           # EDF, but a scene is served as if due at most this after queueing
  max_queued_scenes: 512             # admitted, unanswered scenes; beyond: RESOURCE_EXHAUSTED
  max_queued_agents: 65536           # the same bound in agents (memory); retry-after-ms trailer
  max_queued_mb: 512                 # the same bound in bytes of queued input (inline maps included)
  workers: 1                         # batches running at once per model and device
  prepare_threads: 2                 # CPU threads for map lookup and features (Prepare)
  intra_op_threads: 0                # libtorch threads per worker; 0: cores / workers
predictor:
  kind: hivt                         # hivt, or constant_velocity (the map-free baseline; --predictor)
  # The keys below describe the bundled trained HiVT-64 of models/ (docs/training.md): weights ""
  # keeps it. A weights path of your own replaces it whole: the keys you leave out then take the
  # plain defaults (name hivt, version 0, no osm/no_map weights, trained false, map radii 100/0,
  # HiVT-128 without class input).
  name: hivt-64-av2-small            # reported by GetModelInfo and in every response
  version: "1"
  weights: ""                        # official-format state_dict (torch.save of a dict)
  osm_weights: ""                    # for scenes that use an OSM map; unset: weights serves them
  no_map_weights: ""                 # for scenes without a map; unset: weights serves them
  trained: true                      # false: fixture/random weights; responses say model_trained=false
  device: cpu                        # cpu, cuda or cuda:N (CUDA needs a CUDA libtorch)
  map_radius_m: 100                  # receptive field: lane selection and lane-actor pairs
  osm_map_radius_m: 125              # for scenes that use an OSM map (100-125 m); 0: map_radius_m
  on_missing_map: fallback           # fallback: HD -> OSM -> no map, flagged; fail: FAILED_PRECONDITION
  model:                             # the architecture the weights were trained with
    embed_dim: 64                    # 64 (HiVT-64) or 128 (HiVT-128)
    historical_steps: 50
    future_steps: 60
    num_modes: 6
    num_heads: 8
    num_temporal_layers: 4
    num_global_layers: 3
    local_radius: 50                 # agent-agent interaction radius per time step
    parallel: true                   # all history steps in one pass (same results as per step)
    class_input: true                # AV2 class embedding (weights must have type_embed)
maps:
  hd_map_dir: ""                     # preload every log_map_archive_*.json here (by log id)
  hd_memory_budget_mb: 256           # parsed HD maps; inline request maps are LRU-evicted beyond
  osm:                               # OpenStreetMap regions for map source OSM (and AUTO)
    # regions: city code -> file (.osm, .osm.bz2, .osm.pbf), e.g.
    #   PIT: ../data/osm/pit_bloomfield.navmap.osm
    # Left out: the bundled extracts of data/osm (ATX, MIA, PIT); a list replaces them, {} none.
    memory_budget_mb: 1024           # loaded regions; least recently used evicted beyond
    preload: false                   # true: load every region at start (in the background)
    reload_on_change: true           # a changed file is reloaded; requests keep their version
    max_waiters: 1                   # prepare threads that may wait for a load; others: "loading"
    while_loading: wait              # wait (until the request's deadline), unavailable, fallback
