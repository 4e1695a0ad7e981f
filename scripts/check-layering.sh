#!/usr/bin/env bash
# Fails when a library includes a header of a library above it (docs/architecture.md, layering).
set -euo pipefail
cd "$(dirname "$0")/.."

# library: the libraries of ours it may include (besides itself).
declare -A allowed=(
  [common]=""
  [geo]="common"
  [map]="geo common"
  [model]="common"
  [scene]="map model common geo"
  [training]="scene model map geo common"
  [traffic]="scene map geo common"
  [serving]="scene model map geo common"
  [service]="serving scene model map geo common"
)
status=0
for lib in "${!allowed[@]}"; do
  [ -d "src/$lib" ] || continue
  while IFS=: read -r file line include; do
    target=$(sed -E 's/.*#include "([a-z_]+)\/.*/\1/' <<<"$include")
    [ "$target" = "$lib" ] && continue
    [ "$target" = "hivt" ] || [ "$target" = "grpc" ] && [ "$lib" = "service" ] && continue
    if [[ " ${allowed[$lib]} " != *" $target "* ]]; then
      echo "layering: $file:$line includes $target/ (not allowed from $lib/)"
      status=1
    fi
  done < <(grep -rn --include='*.h' --include='*.cc' -E '^#include "[a-z_]+/' "src/$lib" || true)
done
# Generated protobuf and gRPC types stop at service/, server/ and client/.
if grep -rln --include='*.h' --include='*.cc' -E '#include [<"](grpcpp|hivt/v1)/' \
    src/common src/geo src/map src/scene src/model src/serving 2>/dev/null; then
  echo "layering: gRPC or generated types used below service/"
  status=1
fi
# libtorch stays in model/ and the tensor files of scene/ (the features target).
if grep -rln --include='*.h' -E '#include <(torch|ATen)/' src/common src/geo src/map src/serving \
    src/service 2>/dev/null; then
  echo "layering: a torch header outside model/ and scene/"
  status=1
fi
[ $status -eq 0 ] && echo "layering: ok"
exit $status
