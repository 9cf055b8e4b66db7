#!/usr/bin/python3
"""Checks that the engine's hot loops were compiled to vector code (issue 4).

GCC can leave a loop scalar without a word: the eighth session found the kick/drift pass
running scalar in the copies that ran while -fopt-info-vec reported it vectorised (in other,
inlined copies). No physics test sees that, only the throughput. This reads the disassembly of
a build's dem-bench, or of the engine library of a dispatching build's x86-64-v4 level
(lib/glibc-hwcaps/x86-64-v4/libdem_engine.so.0), (objdump -d -C) and counts, per function, the instructions that use zmm
registers. On an AVX-512 build (any zmm in the engine's force loop), it requires:

  - every kick/drift pass that drifts (Simulation::step's per-range kernel, operator()<rotation,
    uniform, audit, kicks, true, speed, weights known>; the last since the twenty-first
    session): at least --kick-min zmm instructions (1,100-1,660 at the end of the eighth session,
    694-1,662 with the energy audit off; 5-27 when the loop had fallen back to scalar, 89-91
    with it forced scalar, `omp simd safelen(1)`: the loads' transposition's intrinsics; since
    the twelfth session the pass is written for eight lanes (Lanes8) and no longer unrolled
    over its block: 140-231 of 540-790 instructions, 160-303 with the loads' transposition
    into the lanes' registers; a fallback to narrower registers would leave the
    transposition's 24-48);
  - every force evaluation's pair loop (the largest lambda of each compute_forces_impl, in
    each of its two copies, marking the grains it adds to or not, since the twenty-first
    session): at least --force-min (117-183: the contact law's lanes; 87-381 over the two
    copies in the twenty-first session);
  - the contact test's AVX-512 form (find_contacts_avx512): present, at least --test-min.

Portable and AVX2 builds have no zmm: the check then says so and exits 77 (ctest: skipped).

  bench/check_vector_code.py BUILD_DIR/bench/dem-bench|ENGINE_LIBRARY [--kick-min N] [--force-min N] [--test-min N]
"""
import argparse
import collections
import re
import subprocess
import sys

SKIP = 77


def zmm_counts(binary):
    out = subprocess.run(["objdump", "-d", "-C", "--no-show-raw-insn", binary], check=True,
                         capture_output=True, text=True).stdout
    zmm = collections.Counter()
    size = collections.Counter()
    name = None
    header = re.compile(r"^[0-9a-f]+ <(.*)>:$")
    for line in out.splitlines():
        m = header.match(line)
        if m:
            name = m.group(1)
            continue
        if name and "\t" in line:
            size[name] += 1
            if "zmm" in line:
                zmm[name] += 1
    return zmm, size


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("binary")
    p.add_argument("--kick-min", type=int, default=120)
    p.add_argument("--force-min", type=int, default=60)
    p.add_argument("--test-min", type=int, default=20)
    a = p.parse_args()
    zmm, size = zmm_counts(a.binary)

    # The kernel (seven template arguments, the fifth kDrift), not the lambdas that dispatch to it.
    kick = re.compile(r"Simulation::step\(unsigned long\)::\{lambda\(dem::Simulation::step\(unsigned "
                      r"long\)::Partial&, unsigned long, unsigned long\)#\d+\}::operator\(\)"
                      r"<(true|false), (true|false), (true|false), [12], true, (true|false), (true|false)>\(")
    kicks = [n for n in size if kick.search(n)]
    # The pair loop: per compute_forces_impl instantiation and copy (marking or not), its
    # largest lambda.
    # (Its arguments: the thread, and the part with its runs' bounds; the evaluation.)
    args = r"unsigned int(?:, unsigned int)?(?:, unsigned long)?(?:, int, int)?"
    force_lambda = re.compile(r"^(?:auto )?(dem::Simulation::compute_forces_impl<.*?>\(bool, .*?\))::"
                              r"\{lambda\(" + args + r"\)#\d+\}::operator\(\)"
                              r"(<(?:true|false)>)?\(" + args + r"\) const$")
    largest = {}
    for n in size:
        m = force_lambda.match(n)
        key = m and (m.group(1), m.group(2))
        if m and (key not in largest or size[n] > size[largest[key]]):
            largest[key] = n
    forces = sorted(largest.values())
    tests = [n for n in size if "find_contacts_avx512" in n]

    if not forces:
        print("no compute_forces_impl pair loop found in %s: not a dem-bench or engine library? (a "
              "dispatching build keeps the engine in lib/glibc-hwcaps/x86-64-v4/)" % a.binary)
        return 1
    if not any(zmm[n] for n in forces):
        print("no zmm in the force loop: not an AVX-512 build; nothing to check")
        return SKIP

    failures = []
    def check(kind, names, minimum):
        if not names:
            failures.append("no %s found" % kind)
            return
        counts = sorted(zmm[n] for n in names)
        print("%-32s %3d copies, zmm instructions %d..%d (at least %d wanted)"
              % (kind, len(names), counts[0], counts[-1], minimum))
        for n in names:
            if zmm[n] < minimum:
                failures.append("%s: %d zmm instructions of %d in %s" % (kind, zmm[n], size[n], n))
    check("kick/drift pass (drifting)", kicks, a.kick_min)
    check("force loop (pair loop)", forces, a.force_min)
    check("contact test (AVX-512 form)", tests, a.test_min)
    for f in failures:
        print("FAIL: " + f)
    if failures:
        print("a hot loop fell back to scalar code (or was renamed): see docs/performance.md, "
              "'The kick/drift pass in vector lanes', for how to find why (-fdump-tree-vect-details)")
        return 1
    print("vector code where it is expected")
    return 0


if __name__ == "__main__":
    sys.exit(main())
