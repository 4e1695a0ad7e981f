# hivt-server replicas behind an nginx gRPC load balancer, scraped by Prometheus, with a
# Grafana dashboard. From the repository root:
#   docker compose -f deploy/compose/compose.yaml up --build
#   build/release/client/hivt-client bench --target 127.0.0.1:50051 --scenes data/scenes
# Grafana: http://127.0.0.1:3000 (dashboard "hivt-serve"); Prometheus: http://127.0.0.1:9090.
# docs/deployment.md explains the choices.
name: hivt

services:
  hivt:
    build:
      context: ../..
      dockerfile: docker/Dockerfile
    image: hivt-serve:latest
    deploy:
      # `docker compose up --scale hivt=N` overrides this; then restart lb (see nginx.conf).
      replicas: ${HIVT_REPLICAS:-2}
    # Longer than server.drain_timeout_s (10 s): `docker compose stop` lets calls finish.
    stop_grace_period: 15s
    healthcheck:
      # The image's HEALTHCHECK command: gRPC health on the port the server listens on.
      test: ["CMD", "hivt-healthcheck", "--timeout", "3"]
      interval: 5s
      timeout: 5s
      retries: 3
      start_period: 60s
    expose: ["50051", "9464"]

  lb:
    image: nginx:1.26
    depends_on:
      hivt:
        condition: service_healthy
    volumes:
      - ./nginx/nginx.conf:/etc/nginx/nginx.conf:ro
      - ./nginx/grpc_proxy.conf:/etc/nginx/grpc_proxy.conf:ro
    ports: ["127.0.0.1:50051:50051"]

  prometheus:
    image: prom/prometheus:v2.53.0
    command:
      - --config.file=/etc/prometheus/prometheus.yml
      - --storage.tsdb.path=/prometheus
      - --storage.tsdb.retention.time=2d
    volumes:
      - ./prometheus.yml:/etc/prometheus/prometheus.yml:ro
    ports: ["127.0.0.1:9090:9090"]

  grafana:
    image: grafana/grafana:10.4.2
    depends_on: [prometheus]
    environment:
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
      GF_DASHBOARDS_DEFAULT_HOME_DASHBOARD_PATH: /var/lib/grafana/dashboards/hivt.json
    volumes:
      - ./grafana/provisioning:/etc/grafana/provisioning:ro
      - ./grafana/dashboards:/var/lib/grafana/dashboards:ro
    ports: ["127.0.0.1:3000:3000"]
