# hivt-server in the image (docker/Dockerfile): deploy/server.yaml's defaults, except that the
# HD maps of the bundled scenes are preloaded, so that a request may name its map by log id.
# The listen addresses come from the image's command line (0.0.0.0), whatever file is mounted.
maps:
  hd_map_dir: /opt/hivt/maps
