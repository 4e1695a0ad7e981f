# Scrape job for a Prometheus in the cluster (add it to its scrape_configs): one target per
# hivt-server pod, found through the headless Service hivt-server-metrics, which lists pods
# that are not ready too, so that a starting or draining pod's metrics are kept. Replace
# `default` by the namespace. Named hivt like the compose job, so that the Grafana dashboard
# (deploy/compose/grafana/dashboards/hivt.json) works unchanged.
scrape_configs:
  - job_name: hivt
    scrape_interval: 15s
    dns_sd_configs:
      - names: [hivt-server-metrics.default.svc.cluster.local]
        type: A
        port: 9464
        refresh_interval: 15s
