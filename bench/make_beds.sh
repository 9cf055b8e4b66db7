#!/usr/bin/env bash
# Makes the start states the benchmark scenes start from (issue 4), into a folder, once:
# an existing state is kept (delete it to remake it). States are big (1 MB per 10,000 grains):
# never commit them; the default folder is a cache in the build folder.
#
#   bench/make_beds.sh BUILD_DIR [OUT_DIR] [--dt DT] [--scenes "w34_h8 w68_h8 w34_h4_theta50_flow"]
#                      [--flow-time T]
#
# <scene> (e.g. w34_h8, w68_h8): a settled bed, <scene>_settled.txt. The case
# examples/study/<scene>_theta30.toml (or bench/scenes/<scene>_theta30.toml) settled at
# inclination 0 by `dem-bench CASE --write-settled FILE` from the seeded loose layer until the
# kinetic energy per grain is below 1e-5 mgD (at most 40 time units), velocities and spins then
# zeroed. The settling dt (default 2e-4, t_c/25) only makes the bed; the benchmark runs use the
# case's dt.
#
# w68_h8 is not settled but made from the W = 34 bed (made first if missing): two copies side
# by side, the second shifted by 34 D in y, re-sorted in cell order. Settling 20,779 grains
# takes more than 20 minutes on a loaded two-core machine, and a throughput benchmark needs
# a dense bed at rest with the study's packing, which the copies are (the plane y = 34 keeps
# the wall-side layering of both halves; 20,780 grains, one more than the case's holdup).
#
# <study case>_flow (e.g. w34_h4_theta50_flow): a fast, dilute state, <study case>_flow.txt.
# The study case examples/study/<study case>.toml run by `demctl run` (BUILD_DIR/client/demctl,
# one thread, its seed) from its loose layer for T time units (--flow-time, default 100) at
# dt = DT; its /grains/final with velocities and spins, in cell order.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
py=/usr/bin/python3
[[ $# -ge 1 ]] || { sed -n '2,19p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 64; }
build=$(cd "$1" && pwd); shift
out="$build/beds"
if [[ $# -gt 0 && $1 != --* ]]; then out=$1; shift; fi
dt=2e-4; scenes="w34_h8"; flow_time=100
while [[ $# -gt 0 ]]; do
  case $1 in
    --dt) dt=$2; shift 2 ;;
    --scenes) scenes=$2; shift 2 ;;
    --flow-time) flow_time=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 64 ;;
  esac
done
bench="$build/bench/dem-bench"
mkdir -p "$out"

flow_state() {  # STUDY_CASE: the fast, dilute state
  local c=$1 state="$out/${1}_flow.txt" demctl="$build/client/demctl"
  [[ -x $demctl ]] || { echo "no $demctl: ninja -C $build demctl" >&2; exit 66; }
  local src="$root/examples/study/$c.toml"
  [[ -f $src ]] || { echo "no $src" >&2; exit 66; }
  # The study case with a short duration: its transient's start is what makes grains fly; a
  # single thread because results are bitwise reproducible only for a given thread count.
  sed -e "s/^duration = .*/duration = $flow_time/" -e "s/^dt = .*/dt = $dt/" \
      -e "s/^seed = .*/&\nthreads = 1/" \
      "$src" > "$out/${c}_flow.toml"
  "$demctl" run "$out/${c}_flow.toml" -o "$out/${c}_flow.h5" > "$out/${c}_flow.log" 2>&1 ||
    { tail -3 "$out/${c}_flow.log" >&2; exit 1; }
  "$py" - "$out/${c}_flow.h5" "$state.tmp" "$flow_time" "$dt" <<'PY'
import sys
import h5py
import numpy as np
with h5py.File(sys.argv[1], "r") as f:
    g = np.array(f["/grains/final"])  # x y z vx vy vz wx wy wz d
# Cell order (z-major), as dem-bench --write-settled writes beds. The engine reorders grains
# itself when a run is built and every run.sort_interval steps; this order matters only to runs
# with sort_interval = 0 (docs/performance.md compares them).
cell = 1.2
order = np.lexsort((g[:, 0], np.floor(g[:, 1] / cell), np.floor(g[:, 2] / cell)))
g = g[order]
z = g[:, 2]
ke = 0.5 * np.sum(g[:, 3:6] ** 2) / len(g)
with open(sys.argv[2], "w") as out:
    out.write("# fast, dilute state: %s time units at dt = %s from the loose layer; "
              "x y z vx vy vz wx wy wz d\n" % (sys.argv[3], sys.argv[4]))
    out.write("# <v_x> = %.4g, kinetic energy per grain %.4g mgD, z median %.3g, 90th "
              "percentile %.3g, max %.3g\n" % (g[:, 3].mean(), ke, np.median(z),
                                                np.percentile(z, 90), z.max()))
    for r in g:
        out.write(" ".join(repr(float(v)) for v in r) + "\n")
print("<v_x> = %.4g, kinetic energy per grain %.4g mgD, z median %.3g, 90th percentile %.3g, "
      "max %.3g" % (g[:, 3].mean(), ke, np.median(z), np.percentile(z, 90), z.max()))
PY
  mv "$state.tmp" "$state"
  rm -f "$out/${c}_flow.h5" "$out/${c}_flow.xdmf"
  echo "made $state ($(grep -vc '^#' "$state") grains)"
}

for s in $scenes; do
  if [[ $s == *_flow ]]; then
    [[ -s $out/$s.txt ]] && { echo "kept $out/$s.txt"; continue; }
    flow_state "${s%_flow}"
    continue
  fi
  bed="$out/${s}_settled.txt"
  if [[ -s $bed ]]; then echo "kept $bed"; continue; fi
  if [[ $s == w68_h8 ]]; then
    [[ -s $out/w34_h8_settled.txt ]] || "${BASH_SOURCE[0]}" "$build" "$out" --dt "$dt" --scenes w34_h8
    "$py" - "$out/w34_h8_settled.txt" "$bed.tmp" <<'PY'
import sys
import numpy as np
rows = [l.split() for l in open(sys.argv[1]) if l.strip() and not l.startswith('#')]
g = np.array(rows, dtype=float)
second = g.copy()
second[:, 1] += 34.0
g = np.vstack([g, second])
cell = 1.2  # cell order (z-major), as --write-settled writes beds
order = np.lexsort((g[:, 0], np.floor(g[:, 1] / cell), np.floor(g[:, 2] / cell)))
with open(sys.argv[2], "w") as out:
    out.write("# W = 68 bed: two copies of %s side by side (y and y + 34)\n" % sys.argv[1])
    for r in g[order]:
        out.write(" ".join(repr(float(v)) for v in r) + "\n")
PY
    mv "$bed.tmp" "$bed"
    echo "made $bed ($(grep -vc '^#' "$bed") grains)"
    continue
  fi
  [[ -x $bench ]] || { echo "no $bench: ninja -C $build dem-bench" >&2; exit 66; }
  case_file="$root/examples/study/${s}_theta30.toml"
  [[ -f $case_file ]] || case_file="$root/bench/scenes/${s}_theta30.toml"
  "$bench" "$case_file" --dt "$dt" --threads 2 \
    --write-settled "$bed.tmp" 2> "$out/${s}_settle.log"
  mv "$bed.tmp" "$bed"
  echo "made $bed ($(grep -vc '^#' "$bed") grains)"
done
