#!/usr/bin/env bash
# bench/peers/speed_peers.sh end to end, cut short: scene a's case on a quick bed (its loose
# layer after 0.2 time units of fall, velocities zeroed: the settled bed takes minutes, and the
# script keeps a bed it finds), 200 steps, one repeat, dem and dem-noaudit on one and two
# threads pinned to CPUs 0,1 with --each-cpu, and LAMMPS where `lmp` is installed (its one-rank
# runs on each CPU too). The table must hold every row and ratio with numbers; an unknown code
# and --each-cpu with one CPU are refused before anything runs.
#   speed_peers_test.sh SPEED_PEERS_SH DEM_BENCH CASE
set -euo pipefail
script=$1; bench=$2; case_file=$3
[[ $(nproc) -ge 2 ]] || { echo "one CPU: the two-thread, two-CPU runs cannot be made (skipped)"; exit 77; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; [[ -f $tmp/log ]] && tail -30 "$tmp/log" >&2; exit 1; }

mkdir -p "$tmp/build/bench" "$tmp/build/beds"
ln -s "$(cd "$(dirname "$bench")" && pwd)/$(basename "$bench")" "$tmp/build/bench/dem-bench"

"$bench" "$case_file" --write-settled "$tmp/build/beds/w34_h8_settled.txt" --settle-time 0.2 \
  > "$tmp/settle.log" 2>&1 || fail "the quick bed: $(tail -3 "$tmp/settle.log")"
# Refused (exit 64, a message naming the option); were they not, short runs on the quick bed.
set +e
timeout 120 bash "$script" "$tmp/build" "$tmp/out0" --steps 10 --repeat 1 --codes "dem gromacs" > "$tmp/refused1" 2>&1; rc1=$?
timeout 120 bash "$script" "$tmp/build" "$tmp/out0" --steps 10 --repeat 1 --codes dem --threads 1 --cpus 0 --each-cpu > "$tmp/refused2" 2>&1; rc2=$?
timeout 120 bash "$script" "$tmp/build" "$tmp/out0" --steps 10 --repeat 1 --codes dem --peer-skin 0 > "$tmp/refused3" 2>&1; rc3=$?
set -e
[[ $rc3 -eq 64 ]] && grep -q -- "--peer-skin" "$tmp/refused3" || fail "a zero peer skin: exit $rc3, $(cat "$tmp/refused3")"
[[ $rc1 -eq 64 ]] && grep -q -- "--codes" "$tmp/refused1" || fail "unknown code: exit $rc1, $(cat "$tmp/refused1")"
[[ $rc2 -eq 64 ]] && grep -q -- "--each-cpu needs --cpus" "$tmp/refused2" || fail "--each-cpu with one CPU: exit $rc2"

codes="dem dem-noaudit"
command -v lmp > /dev/null && codes="$codes lammps"
bash "$script" "$tmp/build" "$tmp/out" --scene a --steps 200 --repeat 1 --codes "$codes" \
  --threads "1 2" --cpus 0,1 --each-cpu --peer-skin 0.1 > "$tmp/log" 2>&1 || fail "speed_peers.sh exited $?"
table=$tmp/out/speed_a.txt
[[ -s $table ]] || fail "no table $table"
number='[0-9]+(\.[0-9]+)?(e[+-]?[0-9]+)?'
need() {  # a table line starting with $1 (after blanks) and then a positive number
  grep -E -q "^ *$1 +$number" "$table" || fail "no line '$1 <number>' in the table"
}
need "dem +1"
need "dem +2"
need "dem-noaudit +1"
need "dem@cpu2 +1"
need "dem 2 / dem 1 thread +median"
need "dem 2 / dem 1 thread on the slower CPU +median"
need "dem 1 thread, second CPU / first +median"
need "dem-noaudit / dem, 1 thread\(s\) / rank\(s\) +median"
if [[ $codes == *lammps* ]]; then
  need "lammps +1"
  need "lammps@cpu2 +1"
  need "dem / lammps, 1 thread\(s\) / rank\(s\) +median"
  need "lammps 2 / lammps 1 rank +median"
  need "lammps 2 / lammps 1 rank on the slower CPU +median"
fi
grep -E -A1 "^core probe of the first thread's CPU .*median $number" "$table" | grep -E -q "dem_1_1 $number/$number" \
  || fail "the table does not give each run's core probe"
grep -E -q "^core round trip between the two threads' CPUs .*median $number" "$table" \
  || fail "the table does not give the two threads' core round trip"
grep -A1 "^threads' split of the list's pairs at the end" "$table" | grep -E -q "dem_2_1 0\.[0-9]+/0\.[0-9]+" \
  || fail "the table does not give the two threads' split of the pairs"
grep -q "200 steps" "$table" || fail "the table does not give the steps"
grep -q "peers' skin 0.1" "$table" || fail "the table does not give the peers' skin"
if [[ $codes == *lammps* ]]; then
  grep -q "^neighbor *0.1 bin" "$tmp/out/work_a/lammps_1_1.log" || fail "LAMMPS did not run with the skin given"
fi
echo "speed_peers.sh: table complete ($codes)"
