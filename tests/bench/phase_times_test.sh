#!/usr/bin/env bash
# dem-bench's time per phase of each thread (thread_phase_seconds, Simulation::thread_phase_times)
# and the threads' split of the pairs (thread_pair_shares, fractions adding up to one). Phases:
# one entry a thread (one thread is not timed: zeros); the phases of each of two threads add up
# to the time of the parallel regions, so every thread's sum is the same (within the fork's
# latency: 4 % and a millisecond allowed; a phase left out shows when it is more) and no more
# than the timed steps' wall time. 4,000 steps: a thread the kernel holds back at a fork for a
# time slice (a few ms, on a loaded machine) is then within the 4 %. The host can hold a vCPU
# back longer (7 ms of 110 ms seen in CI, with the test run alone): a check of two threads that
# fails is run again, up to three times in all, since a phase left out fails every time and a
# stolen time slice seldom twice. A few seconds.
set -euo pipefail
bench=$1 case=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
check_once() {  # THREADS
  timeout 120 "$bench" "$case" --steps 4000 --threads "$1" --json > "$work/out.json"
  /usr/bin/python3 - "$work/out.json" "$1" <<'PY'
import json, sys
d = json.load(open(sys.argv[1])); threads = int(sys.argv[2])
phases = d["thread_phase_seconds"]
keys = ["rows", "wait_rows", "walls", "wait_walls", "kicks", "wait_end"]
assert len(phases) == threads, f"{len(phases)} entries for {threads} threads"
for p in phases:
    assert sorted(p) == sorted(keys), p
    assert all(p[k] >= 0 for k in keys), p
# The threads' split of the list's pairs at the end: a fraction each, all of them together.
shares = d["thread_pair_shares"]
assert len(shares) == threads and all(0 <= x <= 1 for x in shares) and abs(sum(shares) - 1) < 1e-9, shares
totals = [sum(p[k] for k in keys) for p in phases]
wall = d["wall_seconds"]
rt = d["core_round_trip_ns"]
# The core probe before and after the timed steps: the time of a step of fixed arithmetic,
# throughput-bound and latency-bound, a nanosecond or a few (never zero, negative or unbounded).
probe = d["core_probe_ns"]
assert sorted(probe) == ["latency", "throughput"], probe
assert all(len(probe[k]) == 2 and all(0 < x < 1e6 for x in probe[k]) for k in probe), probe
if threads == 1:
    assert rt is None, rt
    assert totals == [0], phases
else:
    for total in totals:
        assert total <= wall * 1.001 + 1e-4, f"phases {total} s > wall {wall} s"
        assert total > 0.2 * wall, f"phases {total} s of a {wall} s run"
    assert max(totals) - min(totals) <= 0.04 * max(totals) + 0.001, f"threads' totals {totals}"
    # A cache line's round trip between two CPUs: tens to hundreds of ns (milliseconds when the
    # two threads share a CPU and trade time slices), never zero, negative or unbounded.
    assert sorted(rt) == ["after", "before"] and all(0 < rt[k] < 1e9 for k in rt), rt
print(f"{threads} thread(s): totals {totals}, wall {wall}, core round trip {rt}")
PY
}
check() {  # THREADS
  local attempt
  for attempt in 1 2 3; do
    if check_once "$1"; then return 0; fi
    echo "attempt $attempt of 3 with $1 thread(s) failed" >&2
  done
  return 1
}
check 1
if [[ $(nproc) -ge 2 ]]; then check 2; fi
