#!/bin/sh
# The image's HEALTHCHECK (/usr/local/bin/hivt-healthcheck): `hivt-client health` against the
# hivt-server of this container, on the address it serves on:
#   1. HIVT_HEALTH_TARGET (HOST:PORT), if set;
#   2. else the server's own command line (PID 1's, in a container): its last --listen;
#   3. else the server.listen of the --config file it was started with;
#   4. else 127.0.0.1:50051.
# A wildcard host (0.0.0.0, [::]) is probed on loopback. Arguments go to hivt-client health
# (--timeout, and --tls-ca/--tls-cert/--tls-key for a TLS port). Exit 0 when SERVING.
set -eu

# The listen address in a config: `listen:` directly under the top-level `server:` block.
config_listen() {
  awk '
    /^[^[:space:]#]/ { in_server = ($0 ~ /^server:[[:space:]]*(#.*)?$/) }
    in_server && /^[[:space:]]+listen:/ {
      value = $0
      sub(/^[[:space:]]+listen:[[:space:]]*/, "", value)
      sub(/[[:space:]]+#.*$/, "", value)
      gsub(/["'\''[:space:]]/, "", value)
      print value
      exit
    }' "$1" 2>/dev/null || true
}

target=${HIVT_HEALTH_TARGET:-}
if [ -z "$target" ]; then
  listen=""
  config=""
  # PID 1 first: the entrypoint of a container; else the first hivt-server found.
  for cmdline in /proc/1/cmdline /proc/[0-9]*/cmdline; do
    # argv, NUL-separated, one per line.
    args=$(tr '\0' '\n' 2>/dev/null <"$cmdline") || continue
    case "$(printf '%s\n' "$args" | head -n 1)" in
      hivt-server | */hivt-server) ;;
      *) continue ;;
    esac
    next=""
    newline='
'
    old_ifs=$IFS
    IFS=$newline
    # shellcheck disable=SC2086  # split on newlines only: one argument per line
    for arg in $(printf '%s\n' "$args" | tail -n +2); do
      case "$next" in
        listen) listen=$arg ;;
        config) config=$arg ;;
      esac
      next=""
      case "$arg" in
        --listen) next=listen ;;
        --listen=*) listen=${arg#--listen=} ;;
        --config) next=config ;;
        --config=*) config=${arg#--config=} ;;
      esac
    done
    IFS=$old_ifs
    break
  done
  if [ -z "$listen" ] && [ -n "$config" ]; then
    listen=$(config_listen "$config")
  fi
  target=${listen:-127.0.0.1:50051}
fi

port=${target##*:}
host=${target%:*}
case "$host" in
  "" | 0.0.0.0 | "*") host=127.0.0.1 ;;
  "[::]" | "::") host="[::1]" ;;
esac
exec hivt-client health --target "$host:$port" "$@"
