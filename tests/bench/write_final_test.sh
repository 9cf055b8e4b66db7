#!/usr/bin/env bash
# dem-bench --write-final: the state at the end, one grain a line at full precision, is what two
# builds are compared by (docs/performance.md). It must hold every grain, read back as a start
# state, not depend on how the steps were grouped (300 steps against 100 of warm-up and 200
# timed: the same state and energy audit bit for bit), and a path that cannot be written must
# fail naming it, the measurement still printed.
set -euo pipefail
bench=$1 case=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
data() { grep -v '^#' "$1"; }

"$bench" "$case" --steps 300 --write-final "$work/a.txt" > "$work/a.out"
"$bench" "$case" --warmup 100 --steps 200 --write-final "$work/b.txt" > "$work/b.out"
grains=$("$bench" "$case" --steps 1 --json | /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["grains"])')
lines=$(data "$work/a.txt" | wc -l)
[[ $lines == "$grains" ]] || { echo "FAIL: $lines grain lines, $grains grains"; exit 1; }
cmp <(data "$work/a.txt") <(data "$work/b.txt") || { echo "FAIL: 300 steps and 100 + 200 differ"; exit 1; }
# The energy audit's values at the end, printed at full precision, alike too (the audit does
# not depend on how steps are grouped into calls).
audit() { grep '^energy audit at end: residual [-0-9.e+]*, gravity work' "$1"; }
audit "$work/a.out" > /dev/null || { echo "FAIL: no energy audit line"; cat "$work/a.out"; exit 1; }
[[ $(audit "$work/a.out") == "$(audit "$work/b.out")" ]] || { echo "FAIL: the audit of 300 steps and of 100 + 200 differ"; exit 1; }
# The state moved: not the start state written back.
"$bench" "$case" --steps 0 --write-final "$work/start.txt" > /dev/null
if cmp -s <(data "$work/a.txt") <(data "$work/start.txt"); then echo "FAIL: the state did not move"; exit 1; fi
# Read back as a start state (the springs of the contacts are not in it, so it is a new run).
"$bench" "$case" --positions "$work/a.txt" --steps 100 --write-final "$work/c.txt" > /dev/null
data "$work/c.txt" | wc -l | grep -qx "$grains" || { echo "FAIL: the read-back run lost grains"; exit 1; }
set +e
"$bench" "$case" --steps 1 --json --write-final "$work/no/such/dir/f.txt" 2> "$work/err.txt" > "$work/out.json"
rc=$?
set -e
err=$(cat "$work/err.txt")
[[ $rc == 73 && $err == *"no/such/dir/f.txt"* ]] || { echo "FAIL: unwritable path: rc $rc, '$err'"; exit 1; }
# The measurement was printed all the same.
/usr/bin/python3 -c 'import json, sys; d = json.load(open(sys.argv[1])); assert d["steps"] == 1' "$work/out.json" ||
  { echo "FAIL: the unwritable path lost the measurement"; exit 1; }
# The skin the run's lists took is reported: the case's default adapts (run.neighbor_skin_min),
# a fixed one (0) stays at run.neighbor_skin, and on one thread both move the grains alike.
grep -q '^\[run\]$' "$case" || { echo "FAIL: $case has no [run] table"; exit 1; }
sed 's/^\[run\]$/&\nneighbor_skin_min = 0/' "$case" > "$work/fixed.toml"
skins() {  # CASE: min max at_end, from the JSON
  "$bench" "$1" --steps 300 --json --write-final "$2" |
    /usr/bin/python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["neighbor_skin_min"], d["neighbor_skin_max"], d["neighbor_skin_at_end"])'
}
read -r amin amax aend <<< "$(skins "$case" "$work/adaptive.txt")"
read -r fmin fmax fend <<< "$(skins "$work/fixed.toml" "$work/fixed.txt")"
/usr/bin/python3 -c "import sys; a, b, e = map(float, sys.argv[1:]); assert a < b and a <= e <= b, (a, b, e)" "$amin" "$amax" "$aend" ||
  { echo "FAIL: the default skin does not adapt: $amin $amax $aend"; exit 1; }
[[ $fmin == "$fmax" && $fend == "$fmax" ]] || { echo "FAIL: a fixed skin reported $fmin $fmax $fend"; exit 1; }
cmp <(data "$work/adaptive.txt") <(data "$work/fixed.txt") || { echo "FAIL: adaptive and fixed skins differ on one thread"; exit 1; }
echo "ok: $grains grains, 300 = 100 + 200 steps bit for bit, read back, unwritable path refused, skins $amin-$amax (at the end $aend) and fixed $fmax alike"
