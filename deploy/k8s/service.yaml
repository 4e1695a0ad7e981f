# Services over the hivt-server pods. A gRPC client keeps one HTTP/2 connection per address,
# so calls must be balanced per call, not per connection (docs/deployment.md):
# - hivt-server-headless: DNS returns every ready pod's address; clients with the round_robin
#   policy (target dns:///hivt-server-headless.<namespace>.svc.cluster.local:50051) spread
#   calls over all pods and re-resolve when a connection closes.
# - hivt-server: a virtual IP for an L7 proxy (ingress.yaml, a mesh); a plain client through it
#   would pin every call to one pod.
# - hivt-server-metrics (below): for Prometheus.
apiVersion: v1
kind: Service
metadata:
  name: hivt-server-headless
  labels:
    app.kubernetes.io/name: hivt-server
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: hivt-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: kubernetes.io/h2c
---
apiVersion: v1
kind: Service
metadata:
  name: hivt-server
  labels:
    app.kubernetes.io/name: hivt-server
spec:
  selector:
    app.kubernetes.io/name: hivt-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: kubernetes.io/h2c
---
# For Prometheus (prometheus-scrape.yml): every pod's address, ready or not.
apiVersion: v1
kind: Service
metadata:
  name: hivt-server-metrics
  labels:
    app.kubernetes.io/name: hivt-server
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: hivt-server
  ports:
    - name: metrics
      port: 9464
      targetPort: metrics
