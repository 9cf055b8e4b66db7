#!/usr/bin/env bash
# bench/peers/speed_peers.py table with --each-cpu's rows: a runs file of two repeats whose
# one-thread runs swap which CPU is faster. The two-thread rate over the slower CPU's one-thread
# rate of the same repeat, by hand: repeat 1 1.25e6 / 6.667e5 = 1.875, repeat 2 9.091e5 / 5e5 =
# 1.818, median 1.85; over the first CPU's: 1.25, 1.82. A peer's rows alike (ranks): LAMMPS in
# repeat 1, 1e6 grain-steps in 4 s on the first CPU, 5 s on the second, 2.5 s on two ranks:
# 2.00 over the slower, 1.60 over the first. Over the mean of the two CPUs' one-thread rates:
# dem 1.25e6 / 8.333e5 = 1.50 and 9.091e5 / 7.5e5 = 1.21 (median 1.36), LAMMPS 4e5 / 2.25e5 =
# 1.78. An unknown code is refused, naming it.
set -euo pipefail
table=$1
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
cat > "$work/runs.txt" <<'RUNS'
# code threads repeat grains steps wall_s cpu_s [v_x ke_per_grain]
dem 1 1 1000 1000 1.0 1.0
dem@cpu2 1 1 1000 1000 1.5 1.5
dem 2 1 1000 1000 0.8 1.6
dem 1 2 1000 1000 2.0 2.0
dem@cpu2 1 2 1000 1000 1.0 1.0
dem 2 2 1000 1000 1.1 2.2
lammps 1 1 1000 1000 4.0 4.0
lammps@cpu2 1 1 1000 1000 5.0 5.0
lammps 2 1 1000 1000 2.5 5.0
RUNS
out=$(/usr/bin/python3 "$table" table "$work/runs.txt" "title")
echo "$out"
wall=$(sed -n '/^wall-clock/,/^CPU-time/p' <<< "$out")
grep -q 'dem 2 / dem 1 thread on the slower CPU  *median  1.85   same-run: 1.88 1.82$' <<< "$wall" ||
  { echo "FAIL: the slower-CPU ratio"; exit 1; }
grep -q 'dem 2 / dem 1 thread  *median  1.53   same-run: 1.25 1.82$' <<< "$wall" ||
  { echo "FAIL: the first-CPU ratio"; exit 1; }
grep -q 'dem 1 thread, second CPU / first  *median  1.33   same-run: 0.67 2.00$' <<< "$wall" ||
  { echo "FAIL: the CPUs' ratio"; exit 1; }
grep -q 'lammps 2 / lammps 1 rank on the slower CPU  *median  2.00   same-run: 2.00$' <<< "$wall" ||
  { echo "FAIL: the peer's slower-CPU ratio"; exit 1; }
grep -q 'lammps 2 / lammps 1 rank  *median  1.60   same-run: 1.60$' <<< "$wall" ||
  { echo "FAIL: the peer's first-CPU ratio"; exit 1; }
grep -q 'dem 2 / dem 1 thread, mean of the two CPUs  *median  1.36   same-run: 1.50 1.21$' <<< "$wall" ||
  { echo "FAIL: the two CPUs' mean ratio"; exit 1; }
grep -q 'lammps 2 / lammps 1 rank, mean of the two CPUs  *median  1.78   same-run: 1.78$' <<< "$wall" ||
  { echo "FAIL: the peer's two CPUs' mean ratio"; exit 1; }
echo "dem@cpu3 1 1 1000 1000 1.0 1.0" >> "$work/runs.txt"
set +e
err=$(/usr/bin/python3 "$table" table "$work/runs.txt" "title" 2>&1)
rc=$?
set -e
[[ $rc != 0 && $err == *"unknown code(s)"*"dem@cpu3"* ]] || { echo "FAIL: unknown code: rc $rc, '$err'"; exit 1; }
echo "ok"
