#!/usr/bin/env bash
# Throughput of the project's dem-bench against LAMMPS and LIGGGHTS on the same scene (issue 4):
# the same start state (bench/make_beds.sh), the same contact numbers (the study's table in
# LAMMPS' explicit form, bench/peers/materials.py), the same dt and number of steps, this
# machine. LAMMPS runs templates/in.chute.lmp, LIGGGHTS templates/in.chute.liggghts (pair and
# one wall fix per plane, nve/sphere, neighbor 0.2 bin unless --peer-skin, check every step), each on 1 and 2 MPI
# ranks; dem-bench on 1 and 2 threads. One repeat runs every configuration once, in turn, so
# the ratios of one repeat share the machine's load; the tables give medians over repeats.
#
#   bench/peers/speed_peers.sh BUILD_DIR OUT_DIR [--scene a|b|c] [--steps N] [--repeat R]
#                              [--codes "dem dem-noaudit lammps liggghts"] [--threads "1 2"]
#                              [--cpus LIST [--each-cpu]] [--peer-skin S] [--check [N] [--check-mu MU]]
#
#   BUILD_DIR  a build folder holding bench/dem-bench (and client/demctl for scene c's state)
#   OUT_DIR    work files, runs.txt and the table (speed_<scene>.txt)
#   --scene    a: W = 34, H~ = 8, theta = 30, 10,390 grains, settled bed at rest (default)
#              b: the same at W = 68, 20,779 grains
#              c: W = 34, H~ = 4, theta = 50, 5,195 grains, fast and dilute: the study case
#                 100 time units after its release (make_beds.sh ..._flow), with its velocities
#   --codes    dem: the case as it is (the energy audit on, the default); dem-noaudit: the same
#              with run.energy_audit = false, the peers' work (they measure no losses)
#   --steps    steps per run (default 20000), --repeat runs per configuration (default 3)
#   --cpus LIST  pin every run (taskset -c): one thread or rank to LIST's first CPU, two to
#              LIST, e.g. --cpus 0,1. The two vCPUs of the shared VMs these numbers come from
#              ran the same binary 1.2-1.5 times apart at one moment and the other way round an
#              hour later; pinned, a one-thread ratio compares the two codes on one core.
#   --each-cpu   with --cpus A,B: every one-thread (one-rank) run of every code also on B (rows
#              "dem@cpu2", "lammps@cpu2"), and the two-thread (two-rank) ratio also against the
#              slower of the two one-thread runs of each repeat (a static partition runs two
#              threads at the slower vCPU's pace, and so do a peer's two ranks) and against
#              their mean (what the two CPUs give one thread each)
#   --peer-skin S  the peers' Verlet skin, D (default 0.2, their chute examples' and this
#              engine's largest; its skin adapts between run.neighbor_skin_min, 0.05, and 0.2 by
#              default, docs/model.md): a peer's fixed skin is best near 0.05 on scene a's 20,000
#              steps (LAMMPS 1.05x its 0.2; docs/performance.md, twentieth session)
#   --check N  instead of timing: LAMMPS and LIGGGHTS on 1 rank for N steps (default 500)
#              from the scene's start state, <v_x> and kinetic energies side by side
#   --check-mu MU  the check with friction MU for every contact (e.g. 1000: no contact slides,
#              which takes the two peers' different Coulomb caps out of the comparison)
#
# Wall-clock and CPU-time rates both: the machine is shared, and the wall time counts the time
# slices other processes took. dem-bench reports its CPU time; LAMMPS' log gives its loop's
# ("% CPU use"); LIGGGHTS prints none, so each of its ranks runs under /usr/bin/time and a
# zero-step run of the same configuration is subtracted (set-up, reading the data file).
# Runs are niced (nice -n 10). Needs: lammps, liggghts, openmpi-bin (scripts/setup.sh --bench).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
py=/usr/bin/python3
helper="$here/speed_peers.py"
[[ $# -ge 2 ]] || { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed -n 's/^# \{0,1\}//p'; exit 64; }
build=$(cd "$1" && pwd); mkdir -p "$2"; out=$(cd "$2" && pwd); shift 2
scene=a; steps=20000; repeat=3; codes="dem lammps liggghts"; threads="1 2"; check=0; check_mu=""
cpus="" each_cpu=0 peer_skin=0.2
while [[ $# -gt 0 ]]; do
  case $1 in
    --scene) scene=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --repeat) repeat=$2; shift 2 ;;
    --codes) codes=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --cpus) cpus=$2; shift 2 ;;
    --each-cpu) each_cpu=1; shift ;;
    --peer-skin) peer_skin=$2; shift 2 ;;
    --check)
      if [[ $# -gt 1 && $2 != --* ]]; then check=$2; shift 2; else check=500; shift; fi ;;
    --check-mu) check_mu=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 64 ;;
  esac
done
case $scene in
  a) case_file=$root/examples/study/w34_h8_theta30.toml; bed=w34_h8; state=w34_h8_settled.txt ;;
  b) case_file=$root/bench/scenes/w68_h8_theta30.toml; bed=w68_h8; state=w68_h8_settled.txt ;;
  c) case_file=$root/examples/study/w34_h4_theta50.toml; bed=w34_h4_theta50_flow
     state=w34_h4_theta50_flow.txt ;;
  *) echo "--scene: a, b or c" >&2; exit 64 ;;
esac
[[ $peer_skin =~ ^[0-9]*\.?[0-9]+$ && ! $peer_skin =~ ^[0.]+$ ]] ||
  { echo "--peer-skin: the peers' skin in D, a positive number (e.g. 0.05), not '$peer_skin'" >&2; exit 64; }
if [[ $each_cpu -eq 1 && ! $cpus =~ ^[0-9]+,[0-9]+$ ]]; then
  echo "--each-cpu needs --cpus with two CPUs, e.g. --cpus 0,1" >&2; exit 64
fi
second_cpu=${cpus##*,}
# pin_for N: the taskset prefix of a run on N threads or ranks (none without --cpus).
pin_for() {
  [[ -n $cpus ]] || return 0
  if [[ $1 -eq 1 ]]; then echo "taskset -c ${cpus%%,*}"; else echo "taskset -c $cpus"; fi
}
bench="$build/bench/dem-bench"
[[ -x $bench ]] || { echo "no $bench: ninja -C $build dem-bench" >&2; exit 66; }
for c in $codes; do
  case $c in
    lammps) command -v lmp >/dev/null || { echo "no lmp: apt-get install -y lammps" >&2; exit 69; } ;;
    liggghts) command -v liggghts >/dev/null || { echo "no liggghts: apt-get install -y liggghts" >&2; exit 69; } ;;
    dem|dem-noaudit) ;;
    *) echo "--codes: dem, dem-noaudit, lammps, liggghts" >&2; exit 64 ;;
  esac
done
"$root/bench/make_beds.sh" "$build" --scenes "$bed" >&2
state="$build/beds/$state"

read -r length width theta dt <<< "$("$py" "$helper" scene "$case_file")"
"$py" "$helper" data "$state" "$out/start_$scene.data" --length "$length" --width "$width"
read -r -a lvars <<< "$("$py" "$here/crosscheck.py" lammps-vars)"
grains=$(grep -c -v '^#' "$state")
work="$out/work_$scene"; mkdir -p "$work"
# dem-noaudit: the case with run.energy_audit = false (the case files set no energy_audit).
grep -q '^energy_audit' "$case_file" && { echo "$case_file sets energy_audit" >&2; exit 65; }
sed 's/^\[run\]$/&\nenergy_audit = false/' "$case_file" > "$work/noaudit.toml"
grep -q '^energy_audit = false' "$work/noaudit.toml" || { echo "$case_file has no [run]" >&2; exit 65; }
# Each rank under /usr/bin/time: mpirun does not pass its ranks' CPU time on to its parent.
cat > "$work/rank_time.sh" <<'SH'
#!/bin/sh
exec /usr/bin/time -f "%U %S" -o "$RANK_CPU.$OMPI_COMM_WORLD_RANK" "$@"
SH
chmod +x "$work/rank_time.sh"

# peer CODE RANKS STEPS TAG [PIN...]: one LAMMPS or LIGGGHTS run; writes "loop_s cpu_s" to
# $work/TAG.loop (cpu_s: the loop's, from the log, or nan), the sampled state to $work/TAG.out,
# the ranks' process CPU time to $work/TAG.cpu. PIN: the taskset prefix instead of --cpus'.
peer() {
  local code=$1 np=$2 n=$3 tag=$4 exe tmpl every pin
  shift 4
  if [[ $# -gt 0 ]]; then pin="$*"; else pin=$(pin_for "$np"); fi
  case $code in
    lammps) exe=lmp; tmpl=$here/templates/in.chute.lmp ;;
    liggghts) exe=liggghts; tmpl=$here/templates/in.chute.liggghts ;;
  esac
  every=$n; [[ $n -gt 0 ]] || every=1
  [[ $tag == check_* ]] && every=$(( n / 10 > 0 ? n / 10 : 1 ))
  rm -f "$work/$tag".cpu.*
  # Not the OpenMP binding a caller may export for dem-bench: each rank's OpenMP runtime would
  # bind it to the first CPU of the pin, both ranks on one CPU (ten times slower, 2026-12-20).
  (cd "$work" && env -u OMP_PROC_BIND -u OMP_PLACES RANK_CPU="$work/$tag.cpu" OMP_NUM_THREADS=1 nice -n 10 $pin \
     mpirun --allow-run-as-root --oversubscribe --bind-to none -x RANK_CPU -x OMP_NUM_THREADS \
       -np "$np" "$work/rank_time.sh" "$exe" -in "$tmpl" -log "$tag.log" -screen none \
       -var data "$out/start_$scene.data" -var width "$width" -var theta "$theta" \
       -var steps "$n" -var dt "$dt" -var every "$every" -var out "$tag.out" -var skin "$peer_skin" \
       "${lvars[@]}") \
    > "$work/$tag.stdout" 2>&1 || { tail -5 "$work/$tag.log" >&2; exit 1; }
  cat "$work/$tag".cpu.* | awk '{s += $1 + $2} END {printf "%.3f\n", s}' > "$work/$tag.cpu"
  "$py" "$helper" peer-log "$work/$tag.log" > "$work/$tag.loop"
}

if [[ $check -gt 0 ]]; then
  if [[ -n $check_mu ]]; then
    read -r -a lvars <<< "$(echo "${lvars[*]}" | sed -E "s/(-var g[gw]_mu) [^ ]+/\1 $check_mu/g")"
  fi
  peer lammps 1 "$check" check_lammps
  peer liggghts 1 "$check" check_liggghts
  echo "scene $scene: $grains grains, theta = $theta, dt = $dt, $check steps from $state${check_mu:+, friction $check_mu}" \
    | tee "$out/check_$scene.txt"
  "$py" "$helper" check "$work/check_lammps.out" "$work/check_liggghts.out" | tee -a "$out/check_$scene.txt"
  exit 0
fi

# Set-up CPU time of LIGGGHTS (no CPU line in its log): one zero-step run per rank count.
declare -A setup_cpu
for c in $codes; do
  [[ $c == liggghts ]] || continue
  for t in $threads; do
    peer liggghts "$t" 0 "zero_liggghts_$t"
    setup_cpu[$t]=$(cat "$work/zero_liggghts_$t.cpu")
  done
done

runs="$out/runs_$scene.txt"
rm -f "$work"/dem*.json  # the round trips below are this run's
echo "# code threads repeat grains steps wall_s cpu_s [v_x ke_per_grain]" > "$runs"
for r in $(seq 1 "$repeat"); do
  for t in $threads; do
    for c in $codes; do
      tag="${c}_${t}_$r"
      if [[ $c == dem || $c == dem-noaudit ]]; then
        run_case=$case_file; [[ $c == dem ]] || run_case=$work/noaudit.toml
        # dem_run CODE_NAME TAG PIN...: one run, its line in runs
        dem_run() {
          local name=$1 run_tag=$2; shift 2
          OMP_NUM_THREADS=$t nice -n 10 "$@" "$bench" "$run_case" --positions "$state" --steps "$steps" \
            --threads "$t" --json > "$work/$run_tag.json"
          "$py" -c "import json,sys; d=json.load(open(sys.argv[1])); print('$name $t $r', d['grains'], d['steps'], d['wall_seconds'], d['cpu_seconds'])" \
            "$work/$run_tag.json" >> "$runs"
        }
        dem_run "$c" "$tag" $(pin_for "$t")
        if [[ $each_cpu -eq 1 && $t -eq 1 ]]; then
          echo "done: $tag ($(tail -1 "$runs" | cut -d' ' -f6,7) s wall, cpu)" >&2
          tag="${tag}_cpu2"
          dem_run "$c@cpu2" "$tag" taskset -c "$second_cpu"
        fi
      else
        # peer_run CODE_NAME TAG [PIN...]: one run, its line in runs
        peer_run() {
          local name=$1 run_tag=$2 loop cpu end; shift 2
          peer "$c" "$t" "$steps" "$run_tag" "$@"
          read -r loop cpu < "$work/$run_tag.loop"
          if [[ $cpu == nan ]]; then
            cpu=$("$py" -c "print(max(0.0, $(cat "$work/$run_tag.cpu") - ${setup_cpu[$t]}))")
          fi
          end=$(tail -1 "$work/$run_tag.out" | awk -v n="$grains" '{print $2, $3 / n}')
          echo "$name $t $r $grains $steps $loop $cpu $end" >> "$runs"
        }
        peer_run "$c" "$tag"
        if [[ $each_cpu -eq 1 && $t -eq 1 ]]; then
          echo "done: $tag ($(tail -1 "$runs" | cut -d' ' -f6,7) s wall, cpu)" >&2
          tag="${tag}_cpu2"
          peer_run "$c@cpu2" "$tag" taskset -c "$second_cpu"
        fi
      fi
      echo "done: $tag ($(tail -1 "$runs" | cut -d' ' -f6,7) s wall, cpu)" >&2
    done
  done
done

each_note=""; [[ $each_cpu -eq 0 ]] || each_note=", one-thread runs on each"
title="scene $scene: $(basename "$case_file" .toml), $grains grains, start state $(basename "$state"), $steps steps at dt = $dt, $repeat repeat(s), peers' skin $peer_skin${cpus:+, pinned to CPUs $cpus}$each_note, load average $(cut -d' ' -f1-3 /proc/loadavg)"
{ "$py" "$helper" table "$runs" "$title" && "$py" "$helper" round-trips "$work"/dem*.json; } | tee "$out/speed_$scene.txt"
