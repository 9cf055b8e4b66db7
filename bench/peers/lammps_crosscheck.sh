#!/usr/bin/env bash
# Cross-check of the project against LAMMPS (issue 3): one and the same packed bed of the
# study's scene, released from rest on the incline, run by both codes with identical contact
# parameters (explicit form, LAMMPS' gran/hooke/history convention); compares the mean velocity
# V(t) = <v_x> against the spread between slightly different start states of the same code.
#
#   bench/peers/lammps_crosscheck.sh BUILD_DIR OUT_DIR [options]
#
#   BUILD_DIR   a build folder of the project holding client/demctl
#   OUT_DIR     where the table's CSV, the summary and the PNG go (work files in OUT_DIR/work)
#   --angles "30 40"   inclinations, degrees (default "30 40")
#   --members M        start states per code: the bed and M-1 copies with one grain moved by
#                      EPS along x (default 8)
#   --eps EPS          that displacement, D (default 1e-9)
#   --duration T       simulated time of each run from rest, sqrt(D/g) (default 5)
#   --settle T         settling time of the bed at inclination 0 (default 15)
#   --seed S           seed of the loose packing the bed settles from (default 1)
#   --width W --length L --holdup H   scene (default 10 10 4: 764 grains)
#   --jobs J           runs at a time (default 1; at most 2 on a shared machine)
#   --lmp PATH         the LAMMPS binary (default: lmp)
#
# Needs: the Debian package lammps (binary lmp, GRANULAR package), /usr/bin/python3 with
# h5py, numpy, matplotlib. Reduced units: D = 1, m = 1, g = 1. Exit status 0 when the codes
# agree at every angle, 3 when they do not, other values on errors.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
py=/usr/bin/python3
helper="$here/crosscheck.py"

usage() { sed -n '2,25p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 64; }
[[ $# -ge 2 ]] || usage
build=$(cd "$1" && pwd); out=$2; shift 2
angles="30 40"; members=8; eps=1e-9; duration=5; settle=15; seed=1
width=10; length=10; holdup=4; jobs=1; lmp=lmp
dt=1e-4; sample=0.05; skin=0.2
while [[ $# -gt 0 ]]; do
  case $1 in
    --angles) angles=$2; shift 2 ;;
    --members) members=$2; shift 2 ;;
    --eps) eps=$2; shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --settle) settle=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --width) width=$2; shift 2 ;;
    --length) length=$2; shift 2 ;;
    --holdup) holdup=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --lmp) lmp=$2; shift 2 ;;
    -h|--help) usage ;;
    *) echo "unknown option $1" >&2; usage ;;
  esac
done

demctl="$build/client/demctl"
[[ -x $demctl ]] || { echo "no $demctl: build the project first (ninja -C $build demctl)" >&2; exit 66; }
command -v "$lmp" >/dev/null || { echo "no LAMMPS binary '$lmp': apt-get install -y lammps" >&2; exit 69; }
"$lmp" -h 2>/dev/null | grep -c "gran/hooke/history" >/dev/null || { echo "$lmp lacks the GRANULAR package" >&2; exit 69; }

mkdir -p "$out/work"
out=$(cd "$out" && pwd); work="$out/work"
export OMP_NUM_THREADS=1   # one thread each
steps=$("$py" -c "print(round($duration/$dt))")
every=$("$py" -c "print(round($sample/$dt))")
: > "$work/timings.txt"

# timed CODE ANGLE MEMBER CMD...: runs CMD, appends 'code angle member wall cpu steps'.
timed() {
  local code=$1 ang=$2 k=$3; shift 3
  local t0 t1 c0 c1 me=$BASHPID  # this shell: its cutime/cstime grow by the command's CPU time
  t0=$(date +%s.%N)
  c0=$(awk '{print $14+$15+$16+$17}' /proc/$me/stat)
  "$@"
  t1=$(date +%s.%N)
  c1=$(awk '{print $14+$15+$16+$17}' /proc/$me/stat)
  "$py" -c "print('$code $ang $k %.3f %.3f $steps' % ($t1-$t0, ($c1-$c0)/$(getconf CLK_TCK)))" >> "$work/timings.txt"
}

echo "== settling the bed: W=$width L=$length H~=$holdup, seed $seed, $settle time units at inclination 0"
"$py" "$helper" render "$here/templates/settle.toml.in" "$work/settle.toml" \
  SEED="$seed" LENGTH="$length" WIDTH="$width" HOLDUP="$holdup" DT="$dt" SETTLE_DURATION="$settle" SKIN="$skin"
"$demctl" run "$work/settle.toml" -o "$work/settle.h5" > "$work/settle.log" 2>&1 \
  || { tail "$work/settle.log" >&2; exit 70; }
"$py" "$helper" beds "$work/settle.h5" "$work" --length "$length" --width "$width" --members "$members" --eps "$eps"
grains=$(grep -c -v '^#' "$work/bed_0.txt")

read -r -a lvars <<< "$("$py" "$helper" lammps-vars)"

run_project() {  # angle member
  local ang=$1 k=$2
  "$py" "$helper" render "$here/templates/run.toml.in" "$work/project_${ang}_$k.toml" \
    THETA="$ang" MEMBER="$k" BED="bed_$k.txt" LENGTH="$length" WIDTH="$width" DT="$dt" \
    DURATION="$duration" SAMPLE="$sample" SKIN="$skin"
  timed project "$ang" "$k" "$demctl" run "$work/project_${ang}_$k.toml" -o "$work/project_${ang}_$k.h5" \
    > "$work/project_${ang}_$k.log" 2>&1 || { echo "project run theta=$ang state $k failed:" >&2; tail "$work/project_${ang}_$k.log" >&2; return 70; }
}
run_lammps() {  # angle member
  local ang=$1 k=$2
  (cd "$work" && timed lammps "$ang" "$k" "$lmp" -in "$here/templates/in.chute.lmp" -log "lammps_${ang}_$k.log" -screen none \
      -var data "bed_$k.data" -var width "$width" -var theta "$ang" -var steps "$steps" -var dt "$dt" \
      -var every "$every" -var out "lammps_${ang}_$k.txt" -var skin "$skin" "${lvars[@]}") \
    || { echo "LAMMPS run theta=$ang state $k failed:" >&2; tail "$work/lammps_${ang}_$k.log" >&2; return 70; }
}

echo "== runs: theta in {$angles}, $members start states, $duration time units ($steps steps of $dt), both codes, one thread each"
pids=()
for ang in $angles; do
  for k in $(seq 0 $((members - 1))); do
    for code in project lammps; do
      if [[ $jobs -le 1 ]]; then
        "run_$code" "$ang" "$k"
      else
        "run_$code" "$ang" "$k" & pids+=($!)
        if [[ ${#pids[@]} -ge $jobs ]]; then wait "${pids[0]}"; pids=("${pids[@]:1}"); fi
      fi
    done
  done
done
for p in "${pids[@]}"; do wait "$p"; done

echo "== comparison"
status=0
"$py" "$helper" compare "$work" "$out" --angles $angles --members "$members" --dt "$dt" --grains "$grains" || status=$?
echo "LAMMPS version: $("$lmp" -h 2>/dev/null | sed -n "s/^Large-scale.* - //p") ($(command -v "$lmp"))"
exit $status
