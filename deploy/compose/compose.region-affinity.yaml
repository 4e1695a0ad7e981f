# Region affinity (docs/deployment.md): compose.yaml with the load balancer routing each
# region's calls to one replica, by the request header x-hivt-region. From the repository root:
#   docker compose -f deploy/compose/compose.yaml -f deploy/compose/compose.region-affinity.yaml \
#     up --build
# nginx-region-affinity.conf lists the replicas by container name: keep it to HIVT_REPLICAS.
services:
  lb:
    volumes:
      # Replaces compose.yaml's mount of nginx.conf (compose merges volumes by target) and keeps
      # its grpc_proxy.conf.
      - ./nginx/nginx-region-affinity.conf:/etc/nginx/nginx.conf:ro
