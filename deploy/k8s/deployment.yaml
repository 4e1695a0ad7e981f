# hivt-server replicas. Readiness is the gRPC health service, which reports SERVING only once
# the HD maps are preloaded and the model is loaded, and NOT_SERVING from the start of a drain.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: hivt-server
  labels:
    app.kubernetes.io/name: hivt-server
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: hivt-server
  strategy:
    type: RollingUpdate
    rollingUpdate:
      # A new pod is ready before an old one drains: capacity never drops during a rollout.
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: hivt-server
    spec:
      # preStop sleep (5 s) + server.drain_timeout_s (10 s) + time to exit.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: hivt-server
          image: hivt-serve
          args:
            - --config=/etc/hivt/server.yaml
            - --listen=0.0.0.0:50051
            - --metrics-listen=0.0.0.0:9464
          ports:
            - name: grpc
              containerPort: 50051
            - name: metrics
              containerPort: 9464
          # Loading a model and its maps may take a while; liveness waits for the first SERVING.
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 2
            failureThreshold: 60
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          # Long enough not to fire during a drain (NOT_SERVING for up to drain_timeout_s).
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          lifecycle:
            preStop:
              # Endpoint removal reaches kube-proxy, ingress controllers and DNS-resolving
              # clients only after a while; keep serving meanwhile, then SIGTERM drains.
              exec:
                command: ["sleep", "5"]
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            # No CPU limit: throttling inside a batch adds its full period to every request in it.
            limits:
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: config
              mountPath: /etc/hivt
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: hivt-server-config
        - name: tmp
          emptyDir:
            sizeLimit: 64Mi
