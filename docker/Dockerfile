# syntax=docker/dockerfile:1
# hivt-server and hivt-client on Debian 12 with Debian's CPU libtorch. From the repository root:
#   docker build -f docker/Dockerfile -t hivt-serve .
# or, without a Docker daemon or registry, with podman: scripts/build-image.sh.
# The build stage holds the whole toolchain (scripts/debian-packages.txt); the final image holds
# the two binaries, the shared libraries they load (docker/runtime-packages.txt), the config, the
# trained weights and the bundled sample data, and runs as an unprivileged user. docs/deployment.md has the details.

ARG DEBIAN_IMAGE=debian:bookworm-slim

FROM ${DEBIAN_IMAGE} AS build
# The package list before the sources, so that a source change keeps the toolchain layer.
COPY scripts/install-deps.sh scripts/debian-packages.txt /src/scripts/
RUN /src/scripts/install-deps.sh && rm -rf /var/lib/apt/lists/*
COPY . /src
WORKDIR /src
# The debug info stays in this stage (build/release) for symbolising crash reports.
RUN --mount=type=cache,target=/root/.cache/ccache \
    cmake --preset release -DHIVT_BUILD_TESTS=OFF -DHIVT_BUILD_BENCH=OFF \
          -DHIVT_ASSETS_DIR=/opt/hivt \
    && cmake --build --preset release --target hivt-server hivt-client hivt-map \
    && mkdir -p /out \
    && strip --strip-debug -o /out/hivt-server build/release/server/hivt-server \
    && strip --strip-debug -o /out/hivt-client build/release/client/hivt-client \
    && strip --strip-debug -o /out/hivt-map build/release/tools/map/hivt-map

FROM ${DEBIAN_IMAGE}
COPY docker/runtime-packages.txt /tmp/runtime-packages.txt
RUN apt-get update -q \
    && sed -e 's/#.*//' /tmp/runtime-packages.txt \
       | xargs apt-get install -y -q --no-install-recommends \
    && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages.txt \
    && groupadd --system --gid 10001 hivt \
    && useradd --system --uid 10001 --gid hivt --no-create-home --home-dir /nonexistent \
       --shell /usr/sbin/nologin hivt
# Nothing writable by the user but /tmp (a tmpfs or an emptyDir at run time): /var/tmp is /tmp,
# and /run/lock (world-writable in Debian) is for root only.
RUN rm -rf /var/tmp && ln -s /tmp /var/tmp && chmod 0755 /run/lock
COPY --from=build /out/ /usr/local/bin/
# A library missing from runtime-packages.txt fails the image build, not the first start.
RUN ! ldd /usr/local/bin/hivt-server /usr/local/bin/hivt-client | grep 'not found'
COPY docker/server.yaml /etc/hivt/server.yaml
COPY docker/healthcheck.sh /usr/local/bin/hivt-healthcheck
# The embedded defaults' assets (HIVT_ASSETS_DIR above): the trained weights and the OSM
# extracts of data/osm. Sample scenes for hivt-client (bench, eval); their HD maps flat in one
# directory, which hd_map_dir preloads before the server reports SERVING.
COPY models/ /opt/hivt/models/
COPY data/ /opt/hivt/data/
COPY data/scenes/*/log_map_archive_*.json /opt/hivt/maps/
WORKDIR /opt/hivt
# Numeric, so that Kubernetes' runAsNonRoot can verify it.
USER 10001:10001
EXPOSE 50051 9464
# hivt-client health on the port the server listens on (its --listen, else its config's
# server.listen): a command line or config that moves the port moves the probe with it.
HEALTHCHECK --interval=10s --timeout=5s --start-period=60s --retries=3 \
    CMD ["hivt-healthcheck", "--timeout", "3"]
ENTRYPOINT ["hivt-server"]
# All interfaces, whichever config is mounted over /etc/hivt/server.yaml.
CMD ["--config", "/etc/hivt/server.yaml", "--listen", "0.0.0.0:50051", \
     "--metrics-listen", "0.0.0.0:9464"]
