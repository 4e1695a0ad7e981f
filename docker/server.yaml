# hivt-server in the image (docker/Dockerfile): deploy/server.yaml's defaults, except that the
# HD maps of the bundled scenes are preloaded, so that a request may name its map by log id.
# The listen addresses come from the image's command line (0.0.0.0), whatever file is mounted.
server:
  # Plaintext on purpose: in the image the gRPC port sits behind the load balancer (nginx, an
  # ingress or a mesh) that terminates TLS. Mount certificates and set mode tls or mtls to
  # encrypt the hop to the replica as well (docs/deployment.md, "TLS").
  tls:
    mode: plaintext
maps:
  hd_map_dir: /opt/hivt/maps
