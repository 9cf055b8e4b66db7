#!/usr/bin/python3
"""Helpers of bench/peers/speed_peers.sh (throughput of the project against LAMMPS and LIGGGHTS).

    speed_peers.py scene CASE                   print "length width theta dt" of a case file
    speed_peers.py data STATE OUT --length L --width W
                                                a positions file as a data file both peers read
    speed_peers.py peer-log LOG                 print "loop_seconds cpu_seconds" of a peer's log
    speed_peers.py table RUNS TITLE             the tables (medians, same-run ratios)
    speed_peers.py check LAMMPS_OUT LIGGGHTS_OUT   the two peers' <v_x>(t) and energies side by side
    speed_peers.py round-trips JSON...          the core round trips dem-bench measured around its
                                                runs of several threads (the host's placement), and their split;
                                                every run's core probe (the host's share of the core)

Reduced units: D = 1, m = 1, g = 1.
"""
import argparse
import json
import math
import re
import statistics
import sys
import tomllib

DENSITY = 6.0 / math.pi  # m = 1 for D = 1


def cmd_scene(a):
    with open(a.case, "rb") as f:
        c = tomllib.load(f)
    s, r = c["scene"], c["run"]
    print(s["length"], s["width"], s["inclination_deg"], r["dt"])


def cmd_data(a):
    rows = [l.split() for l in open(a.state) if l.strip() and not l.startswith("#")]
    n = len(rows)
    z = [float(r[2]) for r in rows]
    moving = any(len(r) > 3 and any(float(v) != 0.0 for v in r[3:9]) for r in rows)
    # z is shrink-wrapped with a minimum ('m'): the box only has to hold the start state.
    zmax = max(2.0 * max(z), 20.0)
    with open(a.out, "w") as f:
        f.write("start state %s for the speed comparison\n\n%d atoms\n" % (a.state, n))
        # Type 2 has no atoms: LIGGGHTS' walls take their material from it; LAMMPS ignores it.
        f.write("2 atom types\n\n")
        f.write("0 %r xlo xhi\n0 %r ylo yhi\n0 %r zlo zhi\n\nAtoms # sphere\n\n"
                % (a.length, a.width, zmax))
        for i, r in enumerate(rows):
            d = float(r[9]) if len(r) > 9 else 1.0
            f.write("%d 1 %r %r %r %r %r\n" % (i + 1, d, DENSITY, float(r[0]) % a.length,
                                               float(r[1]), float(r[2])))
        if moving:
            f.write("\nVelocities\n\n")
            for i, r in enumerate(rows):
                v = [float(x) for x in (r[3:9] + ["0"] * 6)[:6]]
                f.write("%d %r %r %r %r %r %r\n" % (i + 1, *v))


def peer_log(path):
    """(loop wall seconds, loop CPU seconds of all ranks or None) from a LAMMPS/LIGGGHTS log."""
    text = open(path).read()
    m = re.findall(r"^Loop time of ([0-9.eE+-]+) on (\d+) procs", text, re.M)
    if not m:
        raise SystemExit("peer-log: no 'Loop time' in %s" % path)
    loop, procs = float(m[-1][0]), int(m[-1][1])
    # "99.1% CPU use with 2 MPI tasks x 1 OpenMP threads": the mean over ranks of
    # CPU / wall of the loop, so the loop's CPU time of all ranks is pct * loop * ranks.
    c = re.findall(r"^([0-9.]+)% CPU use with (\d+) MPI tasks x (\d+) OpenMP", text, re.M)
    cpu = float(c[-1][0]) / 100.0 * loop * int(c[-1][1]) * int(c[-1][2]) if c else None
    return loop, cpu, procs


def cmd_peer_log(a):
    loop, cpu, _ = peer_log(a.log)
    print(loop, "nan" if cpu is None else cpu)


def cmd_table(a):
    # RUNS lines: code threads repeat grains steps wall_s cpu_s [v_x ke]
    runs = {}
    ends = {}
    for line in open(a.runs):
        w = line.split()
        if not w or w[0].startswith("#"):
            continue
        code, t, rep, grains, steps = w[0], int(w[1]), int(w[2]), int(w[3]), int(w[4])
        wall, cpu = float(w[5]), float(w[6])
        runs.setdefault((code, t), {})[rep] = (grains * steps / wall,
                                                grains * steps / cpu if cpu == cpu and cpu > 0
                                                else float("nan"))
        if len(w) >= 9:
            ends.setdefault((code, t), []).append((float(w[7]), float(w[8])))
    # "CODE@cpu2": CODE's one-thread runs on the second CPU of --cpus (speed_peers.sh --each-cpu).
    known = ("dem", "dem@cpu2", "dem-noaudit", "dem-noaudit@cpu2", "lammps", "lammps@cpu2",
             "liggghts", "liggghts@cpu2")
    unknown = sorted({k[0] for k in runs} - set(known))
    if unknown:
        raise SystemExit("table: unknown code(s) in %s: %s" % (a.runs, " ".join(unknown)))
    codes = [c for c in known if any(k[0] == c for k in runs)]
    threads = sorted({k[1] for k in runs})
    print(a.title)
    for col, name in ((0, "wall-clock rate, grain-steps per wall second"),
                      (1, "CPU-time rate, grain-steps per CPU second of all threads/ranks")):
        print("\n%s (median, then every run in order)" % name)
        med = {}
        for k in sorted(runs, key=lambda k: (codes.index(k[0]), k[1])):
            vals = [runs[k][r][col] for r in sorted(runs[k])]
            ok = [v for v in vals if v == v]
            med[k] = statistics.median(ok) if ok else float("nan")
            print("  %-16s %d  %10.4g   %s" % (k[0], k[1], med[k], " ".join("%.3g" % v for v in vals)))
        # Same-run ratios: runs of one repeat were interleaved, so they shared the machine's load.
        ours = ("dem", "dem-noaudit")
        peers = ("lammps", "liggghts")
        pairs = [(c, t, peer, t) for c in ours for peer in peers for t in threads]
        pairs += [(c, 2, c, 1) for c in ours + peers] if 1 in threads and 2 in threads else []
        pairs += [("dem-noaudit", t, "dem", t) for t in threads]
        labels = {}
        def unit(c):
            return "thread" if c.split("@")[0] in ours else "rank"
        for c in ours + peers:  # a peer's ranks split the grains statically too
            u = unit(c)
            pairs += [(c + "@cpu2", 1, c, 1), (c, 2, c + "@cpu2", 1), (c, 2, "slower", 1), (c, 2, "mean", 1)]
            labels[(c + "@cpu2", 1, c, 1)] = "%s 1 %s, second CPU / first" % (c, u)
            labels[(c, 2, c + "@cpu2", 1)] = "%s 2 / %s 1 %s on the second CPU" % (c, c, u)
            labels[(c, 2, "slower", 1)] = "%s 2 / %s 1 %s on the slower CPU" % (c, c, u)
            labels[(c, 2, "mean", 1)] = "%s 2 / %s 1 %s, mean of the two CPUs" % (c, c, u)
        for c1, t1, c2, t2 in pairs:
            if c2 in ("slower", "mean"):
                # per repeat, the slower of the one-thread runs on the two CPUs (a static
                # partition runs two threads at the slower vCPU's pace) or their mean (what
                # the two CPUs give one thread each, the fair reference when they drift apart)
                both = [(c1, 1), (c1 + "@cpu2", 1)]
                if (c1, t1) not in runs or any(k not in runs for k in both):
                    continue
                reps = sorted(set(runs[(c1, t1)]).intersection(*(runs[k] for k in both)))
                combine = min if c2 == "slower" else statistics.mean
                r = [runs[(c1, t1)][i][col] / combine([runs[k][i][col] for k in both]) for i in reps]
            else:
                if (c1, t1) not in runs or (c2, t2) not in runs:
                    continue
                reps = sorted(set(runs[(c1, t1)]) & set(runs[(c2, t2)]))
                r = [runs[(c1, t1)][i][col] / runs[(c2, t2)][i][col] for i in reps]
            r = [x for x in r if x == x]
            if not r:
                continue
            label = labels.get((c1, t1, c2, t2))
            if label is None:
                label = ("%s %d / %s %d %s" % (c1, t1, c2, t2, unit(c1))) if c1 == c2 else \
                        ("%s / %s, %d thread(s) / rank(s)" % (c1, c2, t1))
            print("  %-52s median %5.2f   same-run: %s" % (label, statistics.median(r),
                                                          " ".join("%.2f" % x for x in r)))
    if ends:
        # Same physics: the peers' state after the timed steps (the start state is the same).
        print("\nstate at the end of the runs (peers): <v_x>, kinetic energy per grain")
        for k in sorted(ends, key=lambda k: (codes.index(k[0]), k[1])):
            v = ends[k][-1]
            print("  %-9s %d  <v_x> = %.8g  KE/N = %.8g" % (k[0], k[1], v[0], v[1]))


def cmd_round_trips(a):
    # dem-bench's core_round_trip_ns: null for one thread. The host places the two CPUs near
    # each other (about 115 ns) or far apart (about 450 ns) and moves them within minutes:
    # two threads' ratios are read with the placement they ran in (docs/performance.md).
    # With them, the split of the list's pairs between the threads at the run's end
    # (thread_pair_shares): it follows the threads' measured speeds.
    # And every run's core probe (core_probe_ns, throughput): the host takes a share of the
    # core's throughput in phases that come and go within a minute, and this engine's rates
    # follow it (docs/performance.md, twenty-fourth session).
    seen, shares, probes = [], [], []
    for path in a.json:
        with open(path) as f:
            d = json.load(f)
        name = path.rsplit("/", 1)[-1].removesuffix(".json")
        rt = d.get("core_round_trip_ns")
        if rt:
            seen.append((name, rt["before"], rt["after"]))
        split = d.get("thread_pair_shares") or []
        if len(split) > 1:
            shares.append((name, "/".join("%.2f" % x for x in split)))
        probe = (d.get("core_probe_ns") or {}).get("throughput")
        if probe:
            probes.append((name, probe[0], probe[1]))
    if probes:
        every = sorted(x for _, b, e in probes for x in (b, e))
        print("\ncore probe of the first thread's CPU (dem-bench, throughput, ns, before / after each run;"
              " higher: the host shares the core): median %.2f, %.2f-%.2f"
              % (statistics.median(every), every[0], every[-1]))
        print("  " + "  ".join("%s %.2f/%.2f" % x for x in probes))
    if not seen:
        return
    every = sorted(x for _, b, e in seen for x in (b, e))
    print("\ncore round trip between the two threads' CPUs (dem-bench, ns, before / after each run):"
          " median %.0f, %.0f-%.0f" % (statistics.median(every), every[0], every[-1]))
    print("  " + "  ".join("%s %.0f/%.0f" % x for x in seen))
    if shares:
        print("threads' split of the list's pairs at the end of each run (dem-bench, by their measured speeds):")
        print("  " + "  ".join("%s %s" % x for x in shares))


def read_out(path):
    rows = []
    for line in open(path):
        if line.startswith("#") or not line.strip():
            continue
        rows.append([float(x) for x in line.split()])
    return rows


def cmd_check(a):
    lam = {int(r[0]): r[1:] for r in read_out(a.lammps)}
    lig = {int(r[0]): r[1:] for r in read_out(a.liggghts)}
    steps = sorted(set(lam) & set(lig))
    if not steps:
        raise SystemExit("check: no common sampling steps")
    print("LAMMPS against LIGGGHTS, same start state, same contact numbers (1 rank each)")
    print("%8s %16s %16s %9s %14s %14s %9s %12s %12s" % (
        "step", "<v_x> lammps", "<v_x> liggghts", "rel diff", "KE_t lammps", "KE_t liggghts",
        "rel diff", "KE_r lammps", "KE_r liggg."))
    worst_v = worst_k = 0.0
    for s in steps:
        (vl, kl, rl), (vg, kg, rg) = lam[s][:3], lig[s][:3]
        dv = abs(vl - vg) / max(abs(vl), 1e-300)
        dk = abs(kl - kg) / max(abs(kl), 1e-300)
        worst_v, worst_k = max(worst_v, dv), max(worst_k, dk)
        print("%8d %16.10g %16.10g %9.2e %14.8g %14.8g %9.2e %12.6g %12.6g" % (
            s, vl, vg, dv, kl, kg, dk, rl, rg))
    print("largest relative difference: <v_x> %.2e, translational kinetic energy %.2e"
          % (worst_v, worst_k))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("scene"); s.add_argument("case"); s.set_defaults(f=cmd_scene)
    s = sub.add_parser("data"); s.add_argument("state"); s.add_argument("out")
    s.add_argument("--length", type=float, required=True)
    s.add_argument("--width", type=float, required=True); s.set_defaults(f=cmd_data)
    s = sub.add_parser("peer-log"); s.add_argument("log"); s.set_defaults(f=cmd_peer_log)
    s = sub.add_parser("table"); s.add_argument("runs"); s.add_argument("title")
    s.set_defaults(f=cmd_table)
    s = sub.add_parser("check"); s.add_argument("lammps"); s.add_argument("liggghts")
    s.set_defaults(f=cmd_check)
    s = sub.add_parser("round-trips"); s.add_argument("json", nargs="*")
    s.set_defaults(f=cmd_round_trips)
    a = p.parse_args()
    a.f(a)


if __name__ == "__main__":
    main()
