# Scales on CPU: with dynamic batching the model's CPU time grows with the scenes served.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: hivt-server
  labels:
    app.kubernetes.io/name: hivt-server
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: hivt-server
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    # Scale down slowly: every removed pod drains and its clients reconnect.
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
