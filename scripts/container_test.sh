#!/usr/bin/env bash
# Builds the container image (docker/Dockerfile) the podman/buildah way and serves a job from it:
#   scripts/container_test.sh [DEMCTL]
# DEMCTL is the host's demctl (default $DEMCTL, else build/client/demctl). Steps:
#  1. installs podman buildah mmdebstrap uidmap fuse-overlayfs (and hdf5-tools, python3-h5py)
#     if missing;
#  2. makes the local base images debian:bookworm (mmdebstrap minbase) and debian:bookworm-slim
#     (minbase without docs, man pages and locales, as the official slim image) if missing:
#     there is no registry here and no Docker daemon;
#  3. builds the image from a clean export of the committed tree (git archive HEAD, or $DEM_REF)
#     with `podman build --isolation chroot`: the build stage compiles with -DDEM_SIMD=dispatch
#     and runs the test suite; podman's layer cache makes a rebuild of the same tree quick;
#  4. starts demd inside the image through the image's entrypoint with `buildah run --isolation
#     chroot` (the chroot shares the host network) as uid 10001 on a free loopback port, with a
#     token from $DEM_TOKEN, checks that its log names the engine built for the host CPU's
#     highest level (the dispatching build chose it), and checks the image's health check script;
#  5. from the host: a call without the token is refused, `demctl submit --watch` of
#     examples/quick.toml ends SUCCEEDED, `demctl fetch` writes the result, and the file has a
#     non-empty /timeseries/mean_velocity;
#  6. starts demd again over TLS (self-signed key pair mounted as the entrypoint's secrets) and
#     checks health and a listing over TLS;
#  7. stops demd (SIGTERM), removes the working containers and files; the image stays (cache).
# Exit 0: all passed; 77: skipped (DEM_CONTAINER_TEST is not 1, see README "Run as a container").
# Settings: DEM_CONTAINER_TEST=1 (run it), DEM_IMAGE (default dem:test), DEM_REF (default HEAD),
# DEM_CONTEXT (a folder to build instead of the export, e.g. a working tree without build
# folders), DEM_BUILD_JOBS (default 2), DEM_TEST_ARGS (ctest arguments of the image's build
# stage, default -LE 'container|slurm'), DEM_KEEP=1 keeps the working folder.
set -euo pipefail

if [[ "${DEM_CONTAINER_TEST:-0}" != 1 ]]; then
  echo "container_test: skipped (set DEM_CONTAINER_TEST=1: it builds the image, ~30 min)"
  exit 77
fi

repo=$(cd "$(dirname "$0")/.." && pwd)
demctl=${1:-${DEMCTL:-$repo/build/client/demctl}}
[[ -x "$demctl" ]] || { echo "container_test: no demctl at $demctl (give its path)" >&2; exit 64; }
demctl=$(readlink -f "$demctl")
image=${DEM_IMAGE:-dem:test}
ref=${DEM_REF:-HEAD}
jobs=${DEM_BUILD_JOBS:-2}
start=$SECONDS
say() { printf 'container_test [%4ds]: %s\n' $((SECONDS - start)) "$*"; }
fail() { say "FAIL: $*" >&2; exit 1; }

# 1. Tools.
sudo=""
[[ $(id -u) -eq 0 ]] || sudo="sudo"
need=()
for p in podman buildah mmdebstrap uidmap fuse-overlayfs hdf5-tools openssl python3-h5py; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if ((${#need[@]})); then
  say "installing ${need[*]}"
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get update -q
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${need[@]}"
fi

work=$(mktemp -d /tmp/dem-container-test.XXXXXX)
containers=()
servers=()
cleanup() {
  local rc=$?
  ((rc != 77)) || rc=1  # 77 means skipped to ctest: a command that failed with it is a failure
  for pid in "${servers[@]}"; do stop_server "$pid"; done
  for c in "${containers[@]}"; do buildah rm "$c" >/dev/null 2>&1 || true; done
  if [[ "${DEM_KEEP:-0}" == 1 ]]; then say "kept $work"; else rm -rf "$work"; fi
  exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# 2. Base images, made once and kept in podman's storage.
sources=("deb http://deb.debian.org/debian bookworm main"
         "deb http://deb.debian.org/debian bookworm-updates main"
         "deb http://deb.debian.org/debian-security bookworm-security main")
if ! podman image exists docker.io/library/debian:bookworm; then
  say "making the base image debian:bookworm (mmdebstrap minbase)"
  mmdebstrap --quiet --variant=minbase bookworm "$work/bookworm.tar" "${sources[@]}"
  podman import --quiet "$work/bookworm.tar" docker.io/library/debian:bookworm >/dev/null
  rm -f "$work/bookworm.tar"
fi
if ! podman image exists docker.io/library/debian:bookworm-slim; then
  say "making the base image debian:bookworm-slim (minbase without docs, man pages, locales)"
  mmdebstrap --quiet --variant=minbase \
    --dpkgopt='path-exclude=/usr/share/man/*' --dpkgopt='path-exclude=/usr/share/info/*' \
    --dpkgopt='path-exclude=/usr/share/doc/*' --dpkgopt='path-include=/usr/share/doc/*/copyright' \
    --dpkgopt='path-exclude=/usr/share/locale/*' --dpkgopt='path-include=/usr/share/locale/locale.alias' \
    --dpkgopt='path-exclude=/usr/share/groff/*' --dpkgopt='path-exclude=/usr/share/lintian/*' \
    bookworm "$work/slim.tar" "${sources[@]}"
  podman import --quiet "$work/slim.tar" docker.io/library/debian:bookworm-slim >/dev/null
  rm -f "$work/slim.tar"
fi

# 3. The image, from a clean export of the committed tree.
if [[ -n "${DEM_CONTEXT:-}" ]]; then
  cp -a "$DEM_CONTEXT" "$work/ctx"
  revision=unknown
else
  mkdir "$work/ctx"
  git -C "$repo" archive "$ref" | tar -x -C "$work/ctx"
  revision=$(git -C "$repo" describe --always --abbrev=10 "$ref")
  ref="$ref ($revision)"
fi
say "building $image from ${DEM_CONTEXT:-$ref}, -j$jobs"
t0=$SECONDS
test_args=()
[[ -z "${DEM_TEST_ARGS:-}" ]] || test_args=(--build-arg DEM_TEST_ARGS="$DEM_TEST_ARGS")
podman build --isolation chroot --pull=never --format docker --layers "${test_args[@]}" \
  --build-arg DEM_BUILD_JOBS="$jobs" --build-arg DEM_GIT_REVISION="$revision" \
  -t "$image" -f "$work/ctx/docker/Dockerfile" "$work/ctx" >"$work/build.log" 2>&1 ||
  { tail -n 60 "$work/build.log" >&2; fail "podman build failed (log above)"; }
build_s=$((SECONDS - t0))
size=$(podman image inspect --format '{{.Size}}' "$image")
say "built in ${build_s}s, image $((size / 1000000)) MB"
podman image inspect --format '{{.Config.User}} {{.Config.ExposedPorts}} {{.Config.Volumes}}
{{.Config.Entrypoint}} {{.Config.Cmd}} {{.Config.Healthcheck}}' "$image" 2>/dev/null ||
  podman image inspect --format '{{.Config.User}} {{.Config.Entrypoint}} {{.Config.Cmd}}' "$image"
[[ $(podman image inspect --format '{{.Config.User}}' "$image") == 10001:10001 ]] ||
  fail "the image does not run as uid 10001"

free_port() {
  /usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
# start_server NAME ARGS...: starts dem-entrypoint ARGS in a fresh working container; sets $pid.
start_server() {
  local name=$1
  shift
  local c
  c=$(buildah from --pull-never --quiet "$image")
  containers+=("$c")
  buildah run --isolation chroot --user 10001:10001 "$@" "$c" -- dem-entrypoint \
    --listen "127.0.0.1:$port" --data /data >"$work/$name.log" 2>&1 &
  pid=$!
  servers+=("$pid")
  cid=$c
}
# stop_server PID: SIGTERM to demd (the chroot's process, a descendant of buildah run PID).
stop_server() {
  local pid=$1 d
  kill -0 "$pid" 2>/dev/null || return 0
  for d in $(descendants "$pid"); do
    [[ $(cat "/proc/$d/comm" 2>/dev/null) == demd ]] && kill -TERM "$d" 2>/dev/null
  done
  for _ in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -0 "$pid" 2>/dev/null && kill -TERM "$pid" 2>/dev/null
  wait "$pid" 2>/dev/null || true
}
descendants() {
  local p
  for p in $(cat /proc/"$1"/task/*/children 2>/dev/null); do
    echo "$p"
    descendants "$p"
  done
}
# wait_healthy NAME DEMCTL-ARGS...: until `demctl ARGS health` says SERVING (60 s at most).
wait_healthy() {
  local name=$1
  shift
  for _ in $(seq 1 120); do
    "$demctl" "$@" health >/dev/null 2>&1 && return 0
    kill -0 "$pid" 2>/dev/null || { cat "$work/$name.log" >&2; fail "$name: demd exited"; }
    sleep 0.5
  done
  cat "$work/$name.log" >&2
  fail "$name: demd not SERVING after 60 s"
}

# 4. demd from the image, plaintext on loopback, with a token given as an environment variable.
port=$(free_port)
token=$(/usr/bin/python3 -c 'import secrets; print(secrets.token_hex(16))')
start_server plain --env DEM_TOKEN="$token"
wait_healthy plain --server "127.0.0.1:$port"
say "demd in the image serves on 127.0.0.1:$port: $(head -c 300 "$work/plain.log" | grep -o 'demd .* listening[^,]*' | head -1)"
# The image's engine is the dispatching build: the loader must have chosen the highest level
# this host's CPU supports (the image's glibc is Debian 12's, as the host's).
best=x86-64
for level in x86-64-v3 x86-64-v4; do
  if /lib64/ld-linux-x86-64.so.2 --help | grep -Eq "^ +$level \(supported"; then best=$level; fi
done
engine=$(head -c 300 "$work/plain.log" | grep -o '(engine [^)]*)' | head -1 | tr -d '()' | cut -d' ' -f2)
[[ $engine == "$best" ]] || fail "demd in the image runs the engine built for '$engine'; this CPU supports $best"
say "the image's engine runs at $engine, this CPU's highest level"
buildah run --isolation chroot --user 10001:10001 --env DEM_HEALTH_ADDR="127.0.0.1:$port" \
  "$cid" -- dem-healthcheck >/dev/null || fail "the image's health check failed"
say "health check script: SERVING"

# 5. Drive it from the host.
export DEM_SERVER="127.0.0.1:$port"
rc=0
DEM_TOKEN=wrong "$demctl" list >/dev/null 2>&1 || rc=$?
[[ $rc -ne 0 ]] || fail "a wrong token was accepted"
say "a wrong token is refused (demctl exit $rc)"
export DEM_TOKEN="$token"
"$demctl" submit --watch "$work/ctx/examples/quick.toml" >"$work/submit.out" 2>&1 ||
  { cat "$work/submit.out" >&2; fail "demctl submit --watch exited $?"; }
jobname=$("$demctl" --json list | grep -o '"jobs/[^"]*"' | head -1 | tr -d '"')
[[ -n "$jobname" ]] || fail "no job in demctl list"
"$demctl" get "$jobname" | tee "$work/get.out" | grep -q SUCCEEDED ||
  { cat "$work/get.out" >&2; fail "$jobname did not end SUCCEEDED"; }
"$demctl" fetch "$jobname" -o "$work/quick.h5" || fail "demctl fetch exited $?"
h5ls "$work/quick.h5/timeseries" | grep -q '^mean_velocity ' || fail "no /timeseries/mean_velocity"
samples=$(/usr/bin/python3 - "$work/quick.h5" <<'EOF'
import sys, h5py, numpy
with h5py.File(sys.argv[1], "r") as f:
    v = f["/timeseries/mean_velocity"][...]
    print(v.shape[0] if v.shape[0] > 0 and numpy.isfinite(v).all() else 0)
EOF
) || fail "cannot read $work/quick.h5 with h5py"
[[ "${samples:-0}" -gt 0 ]] || fail "/timeseries/mean_velocity is empty"
say "$jobname SUCCEEDED; fetched $(stat -c %s "$work/quick.h5") bytes, /timeseries/mean_velocity has $samples samples"
stop_server "$pid"
unset DEM_SERVER DEM_TOKEN

# 6. TLS from mounted secrets (a self-signed pair naming localhost), health and a listing.
mkdir -m 0755 "$work/secrets"
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 1 \
  -subj /CN=localhost -addext "subjectAltName=DNS:localhost,IP:127.0.0.1" \
  -keyout "$work/secrets/dem_tls_key" -out "$work/secrets/dem_tls_cert" 2>/dev/null
chmod 0644 "$work/secrets/dem_tls_key"  # readable by uid 10001 in the container
port=$(free_port)
start_server tls --volume "$work/secrets:/run/secrets:ro"
wait_healthy tls --server "localhost:$port" --tls-ca "$work/secrets/dem_tls_cert"
grep -q "TLS with /run/secrets/dem_tls_cert" "$work/tls.log" || fail "demd did not start TLS"
buildah run --isolation chroot --user 10001:10001 --volume "$work/secrets:/run/secrets:ro" \
  --env DEM_HEALTH_ADDR="localhost:$port" "$cid" -- dem-healthcheck >/dev/null ||
  fail "the image's health check over TLS failed"
"$demctl" --server "localhost:$port" --tls-ca "$work/secrets/dem_tls_cert" list >/dev/null ||
  fail "demctl list over TLS failed"
rc=0
"$demctl" --server "localhost:$port" health >/dev/null 2>&1 || rc=$?
[[ $rc -ne 0 ]] || fail "a plaintext client reached the TLS server"
say "TLS from mounted secrets: health (host and image) and list over TLS; plaintext refused"
stop_server "$pid"

say "PASS (image build ${build_s}s, total $((SECONDS - start))s)"
