#!/usr/bin/env bash
# Idempotent set-up for a fresh Debian 12 machine: installs the build and runtime
# dependencies from Debian's packages only. Safe to run again; it installs only what is missing.
#   scripts/setup.sh           what building, running and testing need
#   scripts/setup.sh --bench   also the peer codes the benchmarks compare against (LAMMPS,
#                              LIGGGHTS) and the profilers
#   scripts/setup.sh --tsan    also clang and LLVM's OpenMP (scripts/tsan.sh)
set -euo pipefail

packages=(
  g++ cmake ninja-build pkg-config git
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libeigen3-dev libhdf5-dev hdf5-tools libgtest-dev libgmock-dev
  libcli11-dev libtomlplusplus-dev libspdlog-dev nlohmann-json3-dev
  libsqlite3-dev libssl-dev openssl
  python3-h5py python3-numpy python3-matplotlib
  slurm-wlm munge  # the `slurm` tests' one-node cluster (scripts/slurm_cluster.sh)
)

for option in "$@"; do
  case "$option" in
    --bench) packages+=(lammps liggghts time valgrind hyperfine) ;;  # time: /usr/bin/time, speed_peers.sh
    --tsan) packages+=(clang libomp-14-dev) ;;  # scripts/tsan.sh: clang, LLVM's OpenMP and Archer
    *) echo "setup.sh: unknown option $option (--bench, --tsan)" >&2; exit 64 ;;
  esac
done

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "setup: all packages present"
fi
