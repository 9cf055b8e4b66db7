#!/bin/sh
# dem-entrypoint: the image's ENTRYPOINT. Starts demd with the container's defaults, taking the
# token and the TLS key pair from mounted secrets or the environment.
#
#   arguments       demd's options (the image's CMD: --listen 0.0.0.0:50051 --data /data);
#                   --listen and --data are added with those values when missing, so that
#                   `docker run dem --slots 4` works. A first argument that is not an option
#                   runs as a command instead: `docker run --rm dem demctl --version`.
#   token           --token-file from $DEM_TOKEN_FILE, else /run/secrets/dem_token when present
#                   (compose `secrets:`), else $DEM_TOKEN (an env file) written to a private
#                   temporary file. Every client then sends it (demctl: $DEM_TOKEN or --token).
#   TLS             --tls-cert / --tls-key from $DEM_TLS_CERT / $DEM_TLS_KEY, else
#                   /run/secrets/dem_tls_cert and /run/secrets/dem_tls_key when both are present.
#   plaintext       without TLS, demd refuses a non-loopback listen address: set
#                   DEM_ALLOW_PLAINTEXT_REMOTE=1 to serve plaintext anyway (e.g. behind a port
#                   published on the host's loopback only, or inside a private network).
#   DEM_SLOTS       --slots (jobs that run at once) when set.
#   DEM_SECRETS_DIR where the secrets are looked for (default /run/secrets).
# Options given explicitly (e.g. --token-file) win over all of the above.
set -eu

case "${1:-}" in
  "" | -*) ;;
  *) exec "$@" ;;
esac

die() {
  echo "dem-entrypoint: $*" >&2
  exit 64
}
has() {  # has OPTION ARGS...: whether ARGS name OPTION (as "--opt value" or "--opt=value")
  opt=$1
  shift
  for a in "$@"; do
    case "$a" in "$opt" | "$opt"=*) return 0 ;; esac
  done
  return 1
}

secrets=${DEM_SECRETS_DIR:-/run/secrets}

has --listen "$@" || set -- "$@" --listen "${DEM_LISTEN:-0.0.0.0:50051}"
has --data "$@" || set -- "$@" --data "${DEM_DATA:-/data}"
if [ -n "${DEM_SLOTS:-}" ] && ! has --slots "$@"; then set -- "$@" --slots "$DEM_SLOTS"; fi

if ! has --token-file "$@"; then
  if [ -n "${DEM_TOKEN_FILE:-}" ]; then
    [ -r "$DEM_TOKEN_FILE" ] || die "DEM_TOKEN_FILE=$DEM_TOKEN_FILE: not a readable file (uid $(id -u))"
    set -- "$@" --token-file "$DEM_TOKEN_FILE"
  elif [ -e "$secrets/dem_token" ]; then
    [ -r "$secrets/dem_token" ] || die "$secrets/dem_token is not readable by uid $(id -u)"
    set -- "$@" --token-file "$secrets/dem_token"
  elif [ -n "${DEM_TOKEN:-}" ]; then
    umask 077
    dir=$(mktemp -d "${TMPDIR:-/tmp}/dem-token.XXXXXX")
    printf '%s\n' "$DEM_TOKEN" >"$dir/token"
    set -- "$@" --token-file "$dir/token"
  fi
fi
unset DEM_TOKEN

if ! has --tls-cert "$@" && ! has --tls-key "$@"; then
  cert=${DEM_TLS_CERT:-$secrets/dem_tls_cert}
  key=${DEM_TLS_KEY:-$secrets/dem_tls_key}
  if [ -e "$cert" ] || [ -e "$key" ] || [ -n "${DEM_TLS_CERT:-}${DEM_TLS_KEY:-}" ]; then
    [ -r "$cert" ] && [ -r "$key" ] ||
      die "TLS needs both a readable certificate ($cert) and key ($key) (uid $(id -u))"
    set -- "$@" --tls-cert "$cert" --tls-key "$key"
  fi
fi

if ! has --tls-cert "$@" && ! has --allow-plaintext-remote "$@"; then
  case "${DEM_ALLOW_PLAINTEXT_REMOTE:-0}" in
    1 | true | yes) set -- "$@" --allow-plaintext-remote ;;
    *) echo "dem-entrypoint: no TLS key pair (mount dem_tls_cert and dem_tls_key in" \
         "$secrets) and DEM_ALLOW_PLAINTEXT_REMOTE is not set: demd serves loopback only" >&2 ;;
  esac
fi

exec demd "$@"
