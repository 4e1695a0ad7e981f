# Loads the dashboards mounted at /var/lib/grafana/dashboards (deploy/compose/grafana/dashboards).
apiVersion: 1
providers:
  - name: hivt
    folder: hivt-serve
    type: file
    allowUiUpdates: false
    options:
      path: /var/lib/grafana/dashboards
