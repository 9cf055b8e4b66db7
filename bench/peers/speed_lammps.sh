#!/usr/bin/env bash
# Throughput of LAMMPS against the project's dem-bench on the same scene (issue 4): the same
# settled bed (bench/make_beds.sh), the same contact parameters (the study's table in LAMMPS'
# explicit form, bench/peers/materials.py), the same dt and number of steps, on this machine.
# LAMMPS runs bench/peers/templates/in.chute.lmp (the cross-check's input: pair
# gran/hooke/history, one fix wall/gran per wall plane, nve/sphere, neighbor 0.2 bin) on 1 MPI
# rank and on 2; dem-bench on 1 thread and on 2. Each configuration runs REPEAT times, in
# alternation, and the table gives medians (the machine is shared: compare ratios of one run).
#
#   bench/peers/speed_lammps.sh BUILD_DIR OUT_DIR [--bed FILE] [--steps N] [--repeat R]
#                               [--theta DEG] [--lmp PATH]
#
#   BUILD_DIR  a build folder holding bench/dem-bench
#   OUT_DIR    work files and the table (speed.txt)
#   --bed      settled bed (default BUILD_DIR/beds/w34_h8_settled.txt, made if missing)
#   --steps    steps per run (default 20000), --repeat runs per configuration (default 3)
#   --theta    inclination (default 30)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
py=/usr/bin/python3
[[ $# -ge 2 ]] || { sed -n '2,17p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 64; }
build=$(cd "$1" && pwd); mkdir -p "$2"; out=$(cd "$2" && pwd); shift 2
bed=""; steps=20000; repeat=3; theta=30; lmp=lmp; dt=1e-4
while [[ $# -gt 0 ]]; do
  case $1 in
    --bed) bed=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --repeat) repeat=$2; shift 2 ;;
    --theta) theta=$2; shift 2 ;;
    --lmp) lmp=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 64 ;;
  esac
done
bench="$build/bench/dem-bench"
case_file="$root/examples/study/w34_h8_theta${theta}.toml"
[[ -x $bench ]] || { echo "no $bench" >&2; exit 66; }
[[ -f $case_file ]] || { echo "no $case_file" >&2; exit 66; }
command -v "$lmp" >/dev/null || { echo "no LAMMPS '$lmp': apt-get install -y lammps" >&2; exit 69; }
if [[ -z $bed ]]; then
  "$root/bench/make_beds.sh" "$build" >&2
  bed="$build/beds/w34_h8_settled.txt"
fi

# The bed as a LAMMPS data file: atom_style sphere, density 6/pi (m = 1 for D = 1).
"$py" - "$bed" "$out/bed.data" <<'PY'
import math, sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip() and not l.startswith('#')]
L, W = 20.0, 34.0
zmax = max(2 * max(float(r[2]) for r in rows), 20.0)
with open(sys.argv[2], 'w') as f:
    f.write('settled bed for the speed comparison\n\n%d atoms\n1 atom types\n\n' % len(rows))
    f.write('0 %r xlo xhi\n0 %r ylo yhi\n0 %r zlo zhi\n\nAtoms # sphere\n\n' % (L, W, zmax))
    for i, r in enumerate(rows):
        d = float(r[9]) if len(r) > 9 else 1.0
        f.write('%d 1 %r %r %r %r %r\n' % (i + 1, d, 6 / math.pi, float(r[0]) % L, float(r[1]), float(r[2])))
PY
read -r -a lvars <<< "$("$py" "$here/crosscheck.py" lammps-vars)"
grains=$(grep -c -v '^#' "$bed")

: > "$out/runs.txt"  # code threads wall_seconds particle_steps_per_second
for r in $(seq 1 "$repeat"); do
  for t in 1 2; do
    OMP_NUM_THREADS=$t "$bench" "$case_file" --positions "$bed" --steps "$steps" --threads "$t" --json \
      > "$out/dem_${t}_$r.json"
    "$py" -c "import json,sys; d=json.load(open(sys.argv[1])); print('dem', $t, d['wall_seconds'], d['particle_steps_per_second'])" \
      "$out/dem_${t}_$r.json" >> "$out/runs.txt"
    (cd "$out" && OMP_NUM_THREADS=1 mpirun --allow-run-as-root --oversubscribe -np "$t" "$lmp" \
        -in "$here/templates/in.chute.lmp" -log "lammps_${t}_$r.log" -screen none \
        -var data bed.data -var width 34 -var theta "$theta" -var steps "$steps" -var dt "$dt" \
        -var every "$steps" -var out "lammps_vx_${t}_$r.txt" "${lvars[@]}")
    # "Loop time of 12.3 on 2 procs for 20000 steps with 10390 atoms"
    loop=$(sed -n 's/^Loop time of \([0-9.e+-]*\) on .*/\1/p' "$out/lammps_${t}_$r.log" | tail -1)
    "$py" -c "print('lammps', $t, $loop, $grains * $steps / $loop)" >> "$out/runs.txt"
  done
done

"$py" - "$out/runs.txt" "$steps" "$grains" <<'PY' | tee "$out/speed.txt"
import statistics, sys
runs = {}
for line in open(sys.argv[1]):
    code, t, wall, rate = line.split()
    runs.setdefault((code, int(t)), []).append(float(rate))
med = {k: statistics.median(v) for k, v in runs.items()}
print('scene: W=34 L=20 H~=8 (%s grains), %s steps, settled bed; medians of %d runs'
      % (sys.argv[3], sys.argv[2], len(next(iter(runs.values())))))
print('%-8s %7s %22s %s' % ('code', 'threads', 'grain-steps/s (median)', 'all runs'))
for k in sorted(med):
    print('%-8s %7d %22.4g %s' % (k[0], k[1], med[k], ' '.join('%.3g' % r for r in runs[k])))
for t in (1, 2):
    if ('dem', t) in med and ('lammps', t) in med:
        print('dem / lammps, %d thread(s) or rank(s): %.2f' % (t, med[('dem', t)] / med[('lammps', t)]))
if ('dem', 1) in med and ('dem', 2) in med:
    print('dem 2 threads / 1 thread: %.2f' % (med[('dem', 2)] / med[('dem', 1)]))
PY
