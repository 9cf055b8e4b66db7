#!/usr/bin/env bash
# bench/ab_rates.sh, the same-run comparison of two builds: with one build on both sides it
# must print a line per round with both rates and their ratio (on two threads, then both runs'
# core round trips; then both runs' core probes), and a median line whose value lies between
# the rounds' extremes, on one thread and (with two CPUs) on two; a build without dem-bench must
# be refused (exit 66) naming the path, a thread count of 0 and two threads on one CPU refused
# (64). Rates of a tiny case on a shared host are noise: no ratio is asserted.
set -euo pipefail
script=$1 build=$2 case=$3 state=$4
check_form() {  # ab_rates.sh's output, THREADS
  local out=$1 rounds trips=""
  [[ $2 == 1 ]] || trips=' round trips A [0-9]*/[0-9]* B [0-9]*/[0-9]* ns'
  local probes=' probe A [0-9.]*/[0-9.]* B [0-9.]*/[0-9.]* ns'
  rounds=$(grep -c "^round [0-9]* A [0-9.e+]* B [0-9.e+]* B/A [0-9.]*$trips$probes\$" <<< "$out" || true)
  [[ $rounds == 3 ]] || { echo "FAIL: $rounds round lines"; exit 1; }
  /usr/bin/python3 - "$out" <<'PY'
import sys
lines = sys.argv[1].splitlines()
ratios = [float(l.split()[7]) for l in lines if l.startswith("round")]
last = lines[-1].split()
assert last[0:2] == ["median", "B/A"], last
median, low, high = float(last[2]), float(last[6]), float(last[8])
assert low == min(ratios) and high == max(ratios), (low, high, ratios)
assert low <= median <= high and median > 0, (median, low, high)
PY
}
out=$("$script" --state "$state" --steps 50 --rounds 3 "$build" "$case" "$build" "$case")
echo "$out"
check_form "$out" 1
if [[ $(nproc) -ge 2 ]]; then
  out=$("$script" --state "$state" --steps 50 --rounds 3 --cpu 0,1 --threads 2 "$build" "$case" "$build" "$case")
  echo "$out"
  check_form "$out" 2
fi
set +e
"$script" --state "$state" --steps 50 --rounds 1 --threads 0 "$build" "$case" "$build" "$case" 2> /dev/null
rc=$?
set -e
[[ $rc == 64 ]] || { echo "FAIL: --threads 0: rc $rc"; exit 1; }
set +e
err=$("$script" --state "$state" --steps 50 --rounds 1 --threads 2 "$build" "$case" "$build" "$case" 2>&1)
rc=$?
set -e
[[ $rc == 64 && $err == *"--cpu listing several CPUs"* ]] || { echo "FAIL: two threads on one CPU: rc $rc, '$err'"; exit 1; }
set +e
err=$("$script" --state "$state" --steps 50 --rounds 1 /no/such/build "$case" "$build" "$case" 2>&1)
rc=$?
set -e
[[ $rc == 66 && $err == *"/no/such/build/bench/dem-bench"* ]] || { echo "FAIL: missing build: rc $rc, '$err'"; exit 1; }
echo "ok"
