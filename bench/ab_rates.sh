#!/usr/bin/env bash
# ab_rates.sh: two builds (or two cases) of dem-bench alternating on one CPU, the ratio of their
# CPU-time rates (grain-steps per CPU second) per round and its median. On a shared, noisy
# host a change is judged by this same-run ratio, not by rates measured at different times
# (docs/performance.md). With --threads T > 1, on the CPUs --cpu lists (e.g. 0,1): the
# wall-clock rates (the threads' CPU time counts their waits).
#
#   bench/ab_rates.sh --state FILE [--steps N] [--rounds R] [--cpu C] [--threads T]
#                     B_BUILD B_CASE A_BUILD A_CASE
#
# prints one line per round (A's rate, B's rate, B/A; with several threads also each run's
# core round trip before/after, ns: the host's placement of the CPUs, which two threads' rates
# follow; then each run's core probe, throughput before/after, ns: the host's share of the
# core) and then "median B/A ... min ... max".
set -euo pipefail
usage() { sed -n '2,14p' "$0" >&2; exit 64; }
state="" steps=2000 rounds=8 cpu=0 threads=1
while [[ $# -gt 0 && $1 == --* ]]; do
  case $1 in
    --state) state=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --rounds) rounds=$2; shift 2 ;;
    --cpu) cpu=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    *) usage ;;
  esac
done
[[ $# -eq 4 && -n $state && $threads =~ ^[1-9][0-9]*$ ]] || usage
# Several threads pinned to one CPU would measure their time slicing, not the engine.
[[ $threads == 1 || $cpu == *[,-]* ]] ||
  { echo "ab_rates.sh: --threads $threads needs --cpu listing several CPUs (e.g. --cpu 0,1), not '$cpu'" >&2; exit 64; }
b_build=$1 b_case=$2 a_build=$3 a_case=$4
for bench in "$a_build/bench/dem-bench" "$b_build/bench/dem-bench"; do
  [[ -x $bench ]] || { echo "ab_rates.sh: no dem-bench at $bench" >&2; exit 66; }
done
seconds=cpu_seconds
[[ $threads == 1 ]] || seconds=wall_seconds
out=$(mktemp)
trap 'rm -f "$out"' EXIT
# dem-bench's JSON goes to a file first: an interpreter started beside a two-thread run takes
# a CPU from one of its threads (docs/performance.md, eighteenth session).
# rate BUILD CASE: "RATE ROUND_TRIP PROBE" (ROUND_TRIP before/after in ns, or - for one thread
# or a dem-bench that does not measure it; PROBE the core probe's throughput before/after, ns,
# or -: the host's share of the core, which the rates follow, docs/performance.md).
rate() {
  taskset -c "$cpu" "$1/bench/dem-bench" "$2" --positions "$state" --steps "$steps" --threads "$threads" --json > "$out"
  /usr/bin/python3 -c '
import json, sys
d = json.load(open(sys.argv[2]))
rt = d.get("core_round_trip_ns")
probe = (d.get("core_probe_ns") or {}).get("throughput")
print(d["grains"] * d["steps"] / d[sys.argv[1]], "%.0f/%.0f" % (rt["before"], rt["after"]) if rt else "-",
      "%.2f/%.2f" % tuple(probe) if probe else "-")
' "$seconds" "$out"
}
ratios=()
for r in $(seq "$rounds"); do
  read -r a a_trip a_probe <<< "$(rate "$a_build" "$a_case")"
  read -r b b_trip b_probe <<< "$(rate "$b_build" "$b_case")"
  ratio=$(/usr/bin/python3 -c "print(round($b / $a, 4))")
  trips=""
  [[ $threads == 1 ]] || trips=" round trips A $a_trip B $b_trip ns"
  printf 'round %d A %.4g B %.4g B/A %s%s probe A %s B %s ns\n' "$r" "$a" "$b" "$ratio" "$trips" "$a_probe" "$b_probe"
  ratios+=("$ratio")
done
/usr/bin/python3 -c '
import statistics, sys
v = [float(x) for x in sys.argv[1:]]
print("median B/A", round(statistics.median(v), 3), "n", len(v), "min", min(v), "max", max(v))
' "${ratios[@]}"
