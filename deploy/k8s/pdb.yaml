# Node drains and cluster upgrades take one pod at a time.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: hivt-server
  labels:
    app.kubernetes.io/name: hivt-server
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: hivt-server
