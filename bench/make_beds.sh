#!/usr/bin/env bash
# Makes the settled beds the benchmark scenes start from (issue 4), into a folder, once:
# an existing bed is kept (delete it to remake it). Beds are big (1 MB per 10,000 grains):
# never commit them; the default folder is a cache in the build folder.
#
#   bench/make_beds.sh BUILD_DIR [OUT_DIR] [--dt DT] [--scenes "w34_h8 w68_h8"]
#
# Each bed: the study's case examples/study/<scene>_theta30.toml settled at inclination 0 by
# `dem-bench CASE --write-settled FILE` from the seeded loose layer until the kinetic energy per
# grain is below 1e-5 mgD (at most 40 time units), velocities and spins then zeroed. The
# settling dt (default 2e-4, t_c/25) only makes the bed; the benchmark runs use the case's dt.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
[[ $# -ge 1 ]] || { sed -n '2,12p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 64; }
build=$(cd "$1" && pwd); shift
out="$build/beds"
if [[ $# -gt 0 && $1 != --* ]]; then out=$1; shift; fi
dt=2e-4; scenes="w34_h8"
while [[ $# -gt 0 ]]; do
  case $1 in
    --dt) dt=$2; shift 2 ;;
    --scenes) scenes=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 64 ;;
  esac
done
bench="$build/bench/dem-bench"
[[ -x $bench ]] || { echo "no $bench: ninja -C $build dem-bench" >&2; exit 66; }
mkdir -p "$out"
for s in $scenes; do
  bed="$out/${s}_settled.txt"
  if [[ -s $bed ]]; then echo "kept $bed"; continue; fi
  "$bench" "$root/examples/study/${s}_theta30.toml" --dt "$dt" --threads 2 \
    --write-settled "$bed.tmp" 2> "$out/${s}_settle.log"
  mv "$bed.tmp" "$bed"
  echo "made $bed ($(grep -vc '^#' "$bed") grains)"
done
