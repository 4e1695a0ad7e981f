# The server's YAML (deploy/server.yaml lists every key), mounted at /etc/hivt in each pod.
apiVersion: v1
kind: ConfigMap
metadata:
  name: hivt-server-config
  labels:
    app.kubernetes.io/name: hivt-server
data:
  server.yaml: |
    server:
      # The preStop sleep plus this must stay below terminationGracePeriodSeconds.
      drain_timeout_s: 10
      # Plaintext inside the cluster, TLS at the ingress; mount a certificate Secret and set
      # tls or mtls (with cert_file, key_file, client_ca_file) to encrypt pod traffic too.
      tls:
        mode: plaintext
    batching:
      # 0 would mean the node's cores: the process cannot see its CPU request. Keep
      # workers x intra_op_threads at the container's CPU request.
      workers: 1
      intra_op_threads: 2
      prepare_threads: 2
    maps:
      # The image's bundled HD maps; a volume with your own maps can replace the directory.
      hd_map_dir: /opt/hivt/maps
