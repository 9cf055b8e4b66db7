#!/usr/bin/env bash
# A dispatching build (DEM_SIMD=dispatch): the dynamic loader runs the engine's highest level
# this CPU supports (glibc-hwcaps; `ld.so --help` lists the levels and which are supported),
# each level can be forced with --glibc-hwcaps-mask (an unknown name leaves the baseline), and
# every level gives the same final state bit for bit, on one thread and two: a run's results do
# not depend on the machine it lands on. The quick case to its end (50,000 steps: the grains
# land and flow, so any difference in a bit would have grown). A few seconds.
#
#   dispatch_test.sh DEM_BENCH CASE
set -euo pipefail
bench=$1 case=$2
loader=/lib64/ld-linux-x86-64.so.2
[[ -x $loader ]] || { echo "no $loader: not an x86-64 glibc system" >&2; exit 77; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# The levels this build carries beyond the baseline, best first, that this CPU supports.
supported=()
for level in x86-64-v4 x86-64-v3; do
  if "$loader" --help | grep -Eq "^ +$level \(supported"; then supported+=("$level"); fi
done
best=${supported[0]:-x86-64}

run() {  # NAME EXPECTED_LEVEL THREADS [LOADER ARGS...]: runs, checks the level, keeps the state
  local name=$1 expected=$2 threads=$3
  shift 3
  local cmd=("$bench")
  [[ $# -eq 0 ]] || cmd=("$loader" "$@" "$bench")
  timeout 300 "${cmd[@]}" "$case" --steps 50000 --threads "$threads" --json \
    --write-final "$work/$name.txt" > "$work/$name.json"
  local got
  got=$(/usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["engine_instruction_set"])' \
    "$work/$name.json")
  if [[ $got != "$expected" ]]; then
    echo "FAIL: $name ran the engine for $got, expected $expected" >&2
    exit 1
  fi
  grep -v '^#' "$work/$name.txt" > "$work/$name.state"
  echo "$name: engine $got, $threads thread(s)"
}
same() {  # A B: the two runs' final states, bit for bit
  if ! cmp -s "$work/$1.state" "$work/$2.state"; then
    echo "FAIL: the final states of $1 and $2 differ" >&2
    exit 1
  fi
}

run default "$best" 1
run baseline x86-64 1 --glibc-hwcaps-mask none
same default baseline
for level in "${supported[@]}"; do
  run "$level" "$level" 1 --glibc-hwcaps-mask "$level"
  same baseline "$level"
done
if [[ $(nproc) -ge 2 ]]; then
  run default_2 "$best" 2
  run baseline_2 x86-64 2 --glibc-hwcaps-mask none
  same default_2 baseline_2
fi
echo "every level the same state; the loader chose $best"
