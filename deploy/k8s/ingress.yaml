# Optional L7 entry for clients outside the cluster, for the ingress-nginx controller: it
# balances each call over the pods' endpoints. gRPC through it needs TLS (HTTP/2 is
# negotiated by ALPN); create the secret first. Apply with kubectl apply -f.
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: hivt-server
  labels:
    app.kubernetes.io/name: hivt-server
  annotations:
    nginx.ingress.kubernetes.io/backend-protocol: GRPC
    # Requests with inline HD maps: as server.max_message_bytes (16 MiB).
    nginx.ingress.kubernetes.io/proxy-body-size: 16m
spec:
  ingressClassName: nginx
  tls:
    - hosts: [hivt.example.com]
      secretName: hivt-server-tls
  rules:
    - host: hivt.example.com
      http:
        paths:
          - path: /
            pathType: Prefix
            backend:
              service:
                name: hivt-server
                port:
                  name: grpc
