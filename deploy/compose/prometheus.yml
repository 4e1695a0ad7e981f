# Prometheus for deploy/compose: every hivt-server replica, found through Docker's DNS, which
# answers the service name with one address per replica (scaling needs no change here).
global:
  scrape_interval: 5s
  evaluation_interval: 5s

scrape_configs:
  - job_name: hivt
    dns_sd_configs:
      - names: [hivt]
        type: A
        port: 9464
        refresh_interval: 5s
  - job_name: prometheus
    static_configs:
      - targets: ["localhost:9090"]
