# hivt-server configuration: every key with its default. Absent keys keep their defaults;
# unknown keys are errors. Relative paths resolve against this file's directory.
# Flags override: --listen, --metrics-listen, --log-level. Print the effective config with
# `hivt-server --config deploy/server.yaml --print-config`.
server:
  listen: "127.0.0.1:50051"          # gRPC HOST:PORT; port 0 picks a free port (logged)
  metrics_listen: "127.0.0.1:9464"   # Prometheus /metrics HOST:PORT; port 0 picks a free port
  drain_timeout_s: 10                # on SIGTERM/SIGINT: finish in-flight work for this long
  max_message_bytes: 16777216        # request and response size limit (inline maps are MBs)
  log_level: info                    # trace, debug, info, warn, error
limits:
  max_scenes_per_request: 64         # more gives INVALID_ARGUMENT naming the limit
  max_agents_per_scene: 256          # more gives INVALID_ARGUMENT naming the limit
executor:
  worker_threads: 2                  # requests forecast at once (one per core)
  max_queued_requests: 256           # beyond this Predict answers RESOURCE_EXHAUSTED at once
predictor:
  kind: constant_velocity            # the served model (HiVT arrives with its weights)
