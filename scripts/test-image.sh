#!/usr/bin/env bash
# The image stage of CI (docs/deployment.md, "The image, built and started here"): builds
# docker/Dockerfile with podman, or reuses the cached image when its inputs did not change
# (scripts/build-image.sh), then starts it from its own filesystem and checks it
# (tests/deploy/image_test.py): size, no toolchain, non-root and read-only but /tmp, the
# bundled assets, HEALTHCHECK, a forecast from the image's hivt-client and /metrics, then two
# replicas behind deploy/compose's nginx. Needs root. Extra arguments go to build-image.sh.
set -euo pipefail
cd "$(dirname "$0")/.."

# One image stage at a time on a machine: they share podman's storage, tags and mounts.
exec 9>/tmp/hivt-image.lock
flock 9
started=$(date +%s)
# A cold build takes 10 to 30 minutes on 2 cores (docs/deployment.md); CI's limit bounds it.
image=$(scripts/build-image.sh "$@" | tail -n 1)
built=$(date +%s)
echo "test-image: $image ready in $((built - started)) s (built, or cached when unchanged)"
# Every wait in the test has its own deadline; this bounds the whole. Its last line says
# "image_test: N passed, M failed".
exec timeout --kill-after=10 600 /usr/bin/python3 tests/deploy/image_test.py --image "$image" \
  --source-dir "$PWD"
