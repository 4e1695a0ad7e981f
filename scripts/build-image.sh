#!/usr/bin/env bash
# Builds the hivt-serve image with podman (no Docker daemon, no registry needed), caching it
# between runs in podman's storage. From anywhere:
#   scripts/build-image.sh            # docker/Dockerfile -> localhost/hivt-serve:latest
#   scripts/build-image.sh --cuda     # docker/Dockerfile.cuda -> localhost/hivt-serve:cuda
# The Debian 12 base is made from Debian's archive with debootstrap and imported once
# (localhost/hivt-debian:bookworm); HIVT_BASE_IMAGE=debian:bookworm-slim (or --base IMAGE)
# builds from a registry base instead, where one is reachable. `docker build -f docker/Dockerfile .`
# keeps working on its own: the Dockerfile's default base is the registry's.
#
# The build is skipped when an image built from the same inputs exists: a hash over docker/,
# the CMake files, the package lists and every source the build copies (the build context
# minus what the image does not depend on), the Dockerfile and the base image's id, kept as the
# tag hivt-serve:inputs-<hash>. Otherwise podman rebuilds from its layer cache: the toolchain
# layer stays while scripts/debian-packages.txt does not change, and compilation goes through
# the Dockerfile's ccache cache mount, so a source change costs minutes. Older images and build
# stages are pruned afterwards; the build stage of the newest build stays tagged
# (hivt-serve-build:<tag>), which keeps the toolchain layer and the binaries' debug info.
#
# Options: --cuda, --base IMAGE, --tag NAME, --force (build even if cached), --refresh-base
# (debootstrap the base again). Environment: HIVT_BASE_IMAGE, HIVT_PODMAN_ROOT (a separate
# podman storage and cache root, e.g. to measure a cold build), HIVT_DEBIAN_MIRROR,
# HIVT_DEBIAN_SECURITY_MIRROR. Heavy steps run under `nice -n 19`. Run as root.
# Prints the image reference on the last line of stdout.
set -euo pipefail
cd "$(dirname "$0")/.."

cuda=0
force=0
refresh_base=0
base_image=${HIVT_BASE_IMAGE:-}
tag=""
while [ $# -gt 0 ]; do
  case "$1" in
    --cuda) cuda=1 ;;
    --force) force=1 ;;
    --refresh-base) refresh_base=1 ;;
    --base) base_image=$2; shift ;;
    --tag) tag=$2; shift ;;
    -h | --help) sed -n '2,25p' "$0"; exit 0 ;;
    *) echo "build-image: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
if [ "$cuda" = 1 ]; then
  dockerfile=docker/Dockerfile.cuda
  tag=${tag:-localhost/hivt-serve:cuda}
else
  dockerfile=docker/Dockerfile
  tag=${tag:-localhost/hivt-serve:latest}
fi
repository=${tag%:*}
tag_name=${tag##*:}
mirror=${HIVT_DEBIAN_MIRROR:-http://deb.debian.org/debian}
security_mirror=${HIVT_DEBIAN_SECURITY_MIRROR:-http://deb.debian.org/debian-security}
local_base=localhost/hivt-debian:bookworm

log() { echo "build-image: $*" >&2; }

# --- Tools, installed like scripts/install-deps.sh installs the build's packages. -------------
tools=(podman debootstrap)
missing=()
for package in "${tools[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$package")
  fi
done
if [ ${#missing[@]} -gt 0 ]; then
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  log "installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -q >&2
  "${sudo_cmd[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}" >&2
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "build-image: run as root (podman's chroot isolation and debootstrap need it)" >&2
  exit 1
fi

podman_flags=()
if [ -n "${HIVT_PODMAN_ROOT:-}" ]; then
  mkdir -p "$HIVT_PODMAN_ROOT/storage" "$HIVT_PODMAN_ROOT/run" "$HIVT_PODMAN_ROOT/tmp"
  podman_flags=(--root "$HIVT_PODMAN_ROOT/storage" --runroot "$HIVT_PODMAN_ROOT/run")
  # buildah keeps RUN --mount=type=cache directories under TMPDIR: the ccache too.
  export TMPDIR="$HIVT_PODMAN_ROOT/tmp"
fi
podman() { command podman "${podman_flags[@]}" "$@"; }
# The same under nice, which runs the binary, not the function above.
nice_podman() { nice -n 19 podman "${podman_flags[@]}" "$@"; }

# --- The base: debootstrap + import, once. -----------------------------------------------------
make_local_base() {
  local root
  root=$(mktemp -d /var/tmp/hivt-debootstrap.XXXXXX)
  # shellcheck disable=SC2064  # expand now: the directory of this call
  trap "rm -rf '$root'" RETURN
  log "debootstrap --variant=minbase bookworm from $mirror"
  nice -n 19 debootstrap --variant=minbase bookworm "$root" "$mirror" >&2
  # As debian:bookworm-slim: the updates and security suites, no documentation or man pages
  # from later installs, no apt caches.
  rm -f "$root/etc/apt/sources.list"
  cat >"$root/etc/apt/sources.list.d/debian.sources" <<EOF
Types: deb
URIs: $mirror
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: $security_mirror
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
  cat >"$root/etc/dpkg/dpkg.cfg.d/docker" <<'EOF'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/info/*
path-exclude /usr/share/locale/*
path-include /usr/share/locale/locale.alias
EOF
  cat >"$root/etc/apt/apt.conf.d/docker-clean" <<'EOF'
DPkg::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
APT::Update::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
Dir::Cache::pkgcache "";
Dir::Cache::srcpkgcache "";
EOF
  echo 'APT::Install-Recommends "false";' >"$root/etc/apt/apt.conf.d/docker-no-recommends"
  find "$root/usr/share/doc" -mindepth 2 -not -name copyright -not -type d -delete
  find "$root/usr/share/doc" -mindepth 1 -type d -empty -delete
  rm -rf "$root"/usr/share/man/* "$root"/usr/share/info/* "$root"/var/cache/apt/*.bin \
    "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/* "$root"/var/log/*.log \
    "$root"/var/log/apt/* "$root"/tmp/* "$root"/etc/hostname "$root"/etc/machine-id
  log "importing the base as $local_base"
  tar --numeric-owner --xattrs -C "$root" -c . \
    | nice_podman import --change 'CMD ["bash"]' - "$local_base" >&2
}

if [ -z "$base_image" ]; then
  if [ "$refresh_base" = 1 ] || ! podman image exists "$local_base"; then
    make_local_base
  fi
  base_image=$local_base
else
  podman image exists "$base_image" || podman pull "$base_image" >&2
fi
base_id=$(podman image inspect --format '{{.Id}}' "$base_image")

# --- Inputs: what the image depends on. ---------------------------------------------------------
# The build context is the repository minus .dockerignore (git's view of it: tracked files and
# untracked ones that are not ignored, which .gitignore covers like .dockerignore). Left out of
# the hash: what the image's build copies but does not read (docs, tests, benchmarks,
# deployment files, CI and helper scripts other than the package installer).
inputs_hash() {
  local files
  files=$(git ls-files -z --cached --others --exclude-standard \
    | { grep -zv -E '^(docs/|tests/|bench/|deploy/|\.ci/|README\.md$|scripts/)' || true; } \
    | tr '\0' '\n'; printf '%s\n' scripts/install-deps.sh scripts/debian-packages.txt)
  {
    echo "dockerfile=$dockerfile base=$base_id"
    # Files deleted in the work tree but still in git's index are left out.
    printf '%s\n' "$files" | LC_ALL=C sort -u | while IFS= read -r file; do
      if [ -f "$file" ]; then printf "%s\\0" "$file"; fi
    done | xargs -0 -r sha256sum
  } | sha256sum | cut -c1-16
}
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  hash=$(inputs_hash)
else
  hash=nogit-$(date +%s)  # no git: no cache key, always build
fi
cached="$repository:inputs-$tag_name-$hash"

if [ "$force" = 0 ] && podman image exists "$cached"; then
  podman tag "$cached" "$tag"
  log "cached: $tag is $cached (inputs unchanged)"
  echo "$tag"
  exit 0
fi

# --- Build. -------------------------------------------------------------------------------------
build_flags=(--isolation chroot --format docker --layers --build-arg "DEBIAN_IMAGE=$base_image"
             -f "$dockerfile")
started=$(date +%s)
log "building $dockerfile from $base_image (inputs $hash)"
nice_podman build "${build_flags[@]}" -t "$tag" -t "$cached" . >&2
# The build stage under a tag, from the layer cache: pruning keeps it (the toolchain layer
# for the next build, and the unstripped binaries).
nice_podman build "${build_flags[@]}" --target build -t "$repository-build:$tag_name" . \
  >/dev/null
log "built $tag in $(($(date +%s) - started)) s"

# --- Prune: older images of this tag, then what only they used. ----------------------------------
podman images --format '{{.Repository}}:{{.Tag}}' \
  | { grep -E "^$repository:inputs-$tag_name-" || true; } \
  | { grep -v -F -x "$cached" || true; } \
  | while read -r old; do podman rmi "$old" >/dev/null || true; done
podman image prune -f >/dev/null || true
size=$(podman image inspect --format '{{.Size}}' "$tag")
log "$tag: $((size / 1000000)) MB"
echo "$tag"
