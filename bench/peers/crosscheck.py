#!/usr/bin/python3
"""Helpers of bench/peers/lammps_crosscheck.sh (the project against LAMMPS on one packed bed).

    crosscheck.py render TEMPLATE OUT KEY=VALUE ...   fill @KEY@ of a template; the materials
                                                      (@GG_KN@ ... @GW_MU@) are filled from
                                                      materials.py
    crosscheck.py lammps-vars                         print the -var arguments of the materials
    crosscheck.py beds SETTLE.h5 OUTDIR --length L --width W --members M --eps EPS
                                                      write the start states bed_K.txt (project)
                                                      and bed_K.data (LAMMPS), K = 0..M-1
    crosscheck.py compare WORKDIR OUTDIR --angles A [A ...] --members M
                                                      table, results CSV, PNG, verdict

Start states: member 0 is the settled bed itself (velocities zeroed), member K >= 1 is the same
bed with one grain (index K * 7919 mod N) moved by EPS along x. Both codes run every member,
so member K of the project and member K of LAMMPS start from bit-identical states.

Reduced units throughout: D = 1, m = 1, g = 1 (physics.md).
"""
import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import materials  # noqa: E402

DENSITY = 6.0 / math.pi  # m = 1 for D = 1


def material_keys():
    ex = materials.study_explicit()
    keys = {}
    for prefix, name in (("GG", "grain_grain"), ("GW", "grain_wall")):
        p = ex[name]
        # repr: the shortest string that reads back as the very same double in both codes.
        keys[prefix + "_KN"] = repr(float(p["k_n"]))
        keys[prefix + "_GAMMA_N"] = repr(float(p["gamma_n"]))
        keys[prefix + "_KT"] = repr(float(p["k_t"]))
        keys[prefix + "_GAMMA_T"] = repr(float(p["gamma_t"]))
        keys[prefix + "_MU"] = repr(float(p["mu"]))
    return keys


def cmd_render(a):
    keys = material_keys()
    for kv in a.assignments:
        k, _, v = kv.partition("=")
        keys[k] = v
    with open(a.template) as f:
        text = f.read()
    for k, v in keys.items():
        text = text.replace("@" + k + "@", v)
    import re
    left = sorted(set(re.findall(r"@([A-Z_]+)@", text)))
    if left:
        raise SystemExit("render: unfilled keys in %s: %s" % (a.template, left))
    with open(a.out, "w") as f:
        f.write(text)


def cmd_lammps_vars(_a):
    k = material_keys()
    out = []
    for prefix in ("GG", "GW"):
        p = prefix.lower()
        out += ["-var", p + "_kn", k[prefix + "_KN"], "-var", p + "_kt", k[prefix + "_KT"],
                "-var", p + "_gn", k[prefix + "_GAMMA_N"], "-var", p + "_gt", k[prefix + "_GAMMA_T"],
                "-var", p + "_mu", k[prefix + "_MU"]]
    print(" ".join(out))


def cmd_beds(a):
    import h5py
    with h5py.File(a.settle, "r") as f:
        g = np.array(f["/grains/final"])
        ke = np.array(f["/timeseries/kinetic_energy"])
    n = len(g)
    x = np.mod(g[:, 0], a.length)
    pos = np.column_stack([x, g[:, 1], g[:, 2]])
    diam = g[:, 9]
    if pos[:, 1].min() <= 0 or pos[:, 1].max() >= a.width or pos[:, 2].min() <= 0:
        raise SystemExit("beds: a grain centre lies outside the channel")
    os.makedirs(a.outdir, exist_ok=True)
    zmax = max(2.0 * pos[:, 2].max(), 20.0)
    for k in range(a.members):
        p = pos.copy()
        note = "the settled bed"
        if k > 0:
            i = (k * 7919) % n
            p[i, 0] += a.eps
            if p[i, 0] >= a.length:
                p[i, 0] -= 2 * a.eps
            note = "grain %d (0-based) moved by %g D along x" % (i, a.eps)
        with open(os.path.join(a.outdir, "bed_%d.txt" % k), "w") as f:
            f.write("# start state %d: %s; x y z (at rest), D = 1\n" % (k, note))
            for r in p:
                f.write("%r %r %r\n" % (float(r[0]), float(r[1]), float(r[2])))
        with open(os.path.join(a.outdir, "bed_%d.data" % k), "w") as f:
            f.write("start state %d of the cross-check: %s\n\n" % (k, note))
            f.write("%d atoms\n1 atom types\n\n" % n)
            f.write("0 %r xlo xhi\n0 %r ylo yhi\n0 %r zlo zhi\n\n" % (float(a.length), float(a.width), zmax))
            f.write("Atoms # sphere\n\n")
            for i, r in enumerate(p):
                f.write("%d 1 %r %r %r %r %r\n" % (i + 1, float(diam[i]), DENSITY, float(r[0]),
                                                   float(r[1]), float(r[2])))
    print("beds: %d grains, kinetic energy at the end of settling %.3g mgD (%.2g per grain), "
          "bed top z = %.2f D; %d start states (eps = %g D)"
          % (n, ke[-1], ke[-1] / n, pos[:, 2].max(), a.members, a.eps))


def student_t_quantile(p, dof):
    """Quantile of Student's t distribution (no scipy: Simpson integration of the density)."""
    c = math.exp(math.lgamma((dof + 1) / 2.0) - math.lgamma(dof / 2.0)) / math.sqrt(dof * math.pi)

    def cdf(x):
        u = np.linspace(0.0, x, 2001)
        f = c * (1.0 + u * u / dof) ** (-(dof + 1) / 2.0)
        h = u[1] - u[0]
        return 0.5 + h / 3.0 * (f[0] + f[-1] + 4.0 * f[1:-1:2].sum() + 2.0 * f[2:-1:2].sum())

    lo, hi = 0.0, 1000.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cdf(mid) < p else (lo, mid)
    return 0.5 * (lo + hi)


def read_project(path):
    import h5py
    with h5py.File(path, "r") as f:
        step = np.array(f["/timeseries/step"]).astype(np.int64)
        v = np.array(f["/timeseries/mean_velocity"])[:, 0]
    return dict(zip(step.tolist(), v.tolist()))


def read_lammps(path):
    d = np.loadtxt(path, comments="#", ndmin=2)
    return dict(zip(d[:, 0].astype(np.int64).tolist(), d[:, 1].tolist()))


def read_timings(path):
    """Lines 'code angle member wall_s cpu_s steps'."""
    t = {}
    if not os.path.exists(path):
        return t
    with open(path) as f:
        for line in f:
            w = line.split()
            if len(w) == 6:
                t[(w[0], w[1], int(w[2]))] = (float(w[3]), float(w[4]), int(w[5]))
    return t


def cmd_compare(a):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(a.outdir, exist_ok=True)
    timings = read_timings(os.path.join(a.workdir, "timings.txt"))
    rows = []
    summary = []
    fig, axes = plt.subplots(2, len(a.angles), figsize=(6.0 * len(a.angles), 7.0), squeeze=False,
                             gridspec_kw=dict(height_ratios=[2, 1]), sharex=True)
    for col, ang in enumerate(a.angles):
        P = [read_project(os.path.join(a.workdir, "project_%s_%d.h5" % (ang, k))) for k in range(a.members)]
        L = [read_lammps(os.path.join(a.workdir, "lammps_%s_%d.txt" % (ang, k))) for k in range(a.members)]
        steps = sorted(set.intersection(*[set(s) for s in P + L]))
        if not steps:
            raise SystemExit("compare: no common sampling steps for theta = %s" % ang)
        steps = np.array(steps)
        t = steps * a.dt
        vp = np.array([[p[s] for s in steps] for p in P])  # members x samples
        vl = np.array([[l[s] for s in steps] for l in L])
        # Within-code spread: the largest difference between two start states of the same code
        # (the range of each code's ensemble; the larger of the two codes).
        spread = np.maximum(vp.max(0) - vp.min(0), vl.max(0) - vl.min(0))
        diff0 = np.abs(vp[0] - vl[0])          # identical start state, the headline
        diffk = np.abs(vp - vl)                # every member: project vs LAMMPS
        # Pointwise count (information only): points where a cross-code difference exceeds the
        # within-code spread plus a floor (the spread is 0 at t = 0 by construction).
        floor = a.floor
        flagged = int(np.sum(diffk > spread[None, :] + floor))
        flagged0 = int(np.sum(diff0 > spread + floor))
        within = []
        for X in (vp, vl):
            for i in range(a.members):
                for j in range(i + 1, a.members):
                    within.append(np.abs(X[i] - X[j]))
        within = np.array(within)
        rms_cross = float(np.sqrt(np.mean(diffk ** 2)))
        rms_within = float(np.sqrt(np.mean(within ** 2)))
        # Ensemble means and their difference against its standard error: a systematic offset
        # between the codes would show here even where single curves are lost in the chaos.
        mp, ml = vp.mean(0), vl.mean(0)
        if a.members > 1:
            se = np.sqrt(vp.var(0, ddof=1) / a.members + vl.var(0, ddof=1) / a.members)
        else:
            se = np.zeros_like(mp)
        z = np.abs(mp - ml) / (se + a.se_floor)
        # Threshold: Student's t at 99.9 % two-sided with 2 (M - 1) degrees of freedom; V(t) is
        # correlated over ~0.5 time units, so a 5-unit window holds ~10 independent tests and
        # the chance of a false alarm over the window is ~1 %.
        z_max = student_t_quantile(0.9995, 2 * (a.members - 1)) if a.members > 1 else float("inf")
        # Verdict: (A) the cross-code difference of the bit-identical start state stays within the
        # largest within-code spread of the window; (B) no systematic offset of the ensemble
        # means beyond z_max standard errors; (C) cross-code differences are, in rms, not larger than
        # within-code ones by more than the sampling noise of a few members allows (x 1.5).
        ok_a = diff0.max() <= spread.max()
        ok_b = z.max() <= z_max
        ok_c = rms_cross <= 1.5 * rms_within
        # (D) before the chaos takes over (t before the spread first exceeds PRE_LEVEL): both codes start bit-identical, so their
        # difference is round-off amplified by the chaos and must stay below the spread grown
        # from the EPS perturbations; any real difference of the contact law shows here first.
        above = np.nonzero(spread > a.pre_level)[0]
        t_chaos = t[above[0]] if len(above) else t[-1] + 1.0
        pre = (t < t_chaos) & (t > 0)
        ok_d = bool(np.all(diff0[pre] <= spread[pre]))
        ratio_pre = float(np.max(diff0[pre] / spread[pre])) if pre.any() else float("nan")
        t_pre = float(t[pre][-1]) if pre.any() else float("nan")
        ok = ok_a and ok_b and ok_c and ok_d
        s = dict(theta=ang, n_samples=len(steps), t_end=float(t[-1]), max_diff0=float(diff0.max()),
                 t_max_diff0=float(t[np.argmax(diff0)]), max_diff_all=float(diffk.max()),
                 max_spread=float(spread.max()), t_max_spread=float(t[np.argmax(spread)]),
                 rms_cross=rms_cross, rms_within=rms_within, flagged=flagged, flagged0=flagged0,
                 n_points=int(diffk.size), n_samples0=int(diff0.size),
                 max_mean_diff=float(np.abs(mp - ml).max()), max_se=float(se.max()),
                 max_z=float(z.max()), t_max_z=float(t[np.argmax(z)]), z_max=float(z_max),
                 V_end_project=float(mp[-1]), V_end_lammps=float(ml[-1]),
                 ratio_pre=ratio_pre, t_pre=t_pre,
                 ok_a=bool(ok_a), ok_b=bool(ok_b), ok_c=bool(ok_c), ok_d=ok_d, agree=bool(ok))
        # First time the difference (or spread) passes 1e-3: where chaos takes over.
        def first_above(x, lvl=1e-3):
            i = np.nonzero(x > lvl)[0]
            return float(t[i[0]]) if len(i) else float("nan")
        s["t_diff0_above_1e-3"] = first_above(diff0)
        s["t_spread_above_1e-3"] = first_above(spread)
        tp = [timings.get(("project", ang, k)) for k in range(a.members)]
        tl = [timings.get(("lammps", ang, k)) for k in range(a.members)]
        if all(tp) and all(tl):
            s["project_wall_s"] = float(np.mean([x[0] for x in tp]))
            s["project_cpu_s"] = float(np.mean([x[1] for x in tp]))
            s["lammps_wall_s"] = float(np.mean([x[0] for x in tl]))
            s["lammps_cpu_s"] = float(np.mean([x[1] for x in tl]))
            s["steps"] = tp[0][2]
        summary.append(s)
        for i in range(len(steps)):
            rows.append((ang, t[i], vp[0, i], vl[0, i], diff0[i], spread[i], mp[i], ml[i]))

        ax = axes[0, col]
        for k in range(a.members):
            ax.plot(t, vp[k], color="C0", lw=0.8, alpha=0.6 if k else 1.0,
                    label="project" if k == 0 else None)
            ax.plot(t, vl[k], color="C3", lw=0.8, ls="--", alpha=0.6 if k else 1.0,
                    label="LAMMPS" if k == 0 else None)
        lo = np.minimum(vp.min(0), vl.min(0))
        hi = np.maximum(vp.max(0), vl.max(0))
        ax.fill_between(t, lo, hi, color="0.8", label="all start states, both codes")
        ax.set_ylabel("V(t) = <v_x>  [sqrt(gD)]")
        ax.set_title("theta = %s deg, N = %d, %d start states" % (ang, a.grains, a.members))
        ax.legend(loc="upper left", fontsize=8)
        ax2 = axes[1, col]
        ax2.semilogy(t, np.maximum(diff0, 1e-12), color="k", lw=1, label="|V_project - V_lammps| (state 0)")
        ax2.semilogy(t, np.maximum(spread, 1e-12), color="C2", lw=1, label="within-code spread")
        ax2.axhline(floor, color="0.5", lw=0.6, ls=":")
        ax2.set_xlabel("t  [sqrt(D/g)]")
        ax2.set_ylabel("difference [sqrt(gD)]")
        ax2.set_ylim(1e-10, 1)
        ax2.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    png = os.path.join(a.outdir, "lammps_crosscheck.png")
    fig.savefig(png, dpi=90)

    csv = os.path.join(a.outdir, "lammps_crosscheck.csv")
    with open(csv, "w") as f:
        f.write("# bench/peers/lammps_crosscheck.sh: V(t) of start state 0 in both codes, the within-code\n")
        f.write("# spread (largest difference between two start states of one code) and ensemble means.\n")
        f.write("# Reduced units: t in sqrt(D/g), V in sqrt(gD).\n")
        f.write("theta_deg,t,V_project,V_lammps,abs_diff,seed_spread,V_project_mean,V_lammps_mean\n")
        for r in rows:
            f.write("%s,%.4f,%.9f,%.9f,%.3e,%.3e,%.9f,%.9f\n" % r)
    summ = os.path.join(a.outdir, "lammps_crosscheck_summary.txt")
    with open(summ, "w") as f:
        for s in summary:
            f.write(" ".join("%s=%s" % (k, ("%.4g" % v) if isinstance(v, float) else v) for k, v in s.items()) + "\n")

    # The table on stdout.
    for s in summary:
        ang = s["theta"]
        print()
        print("theta = %s deg: V(t) from rest, start state 0 (bit-identical in both codes)" % ang)
        print("%7s %12s %12s %10s %12s" % ("t", "V_project", "V_lammps", "|diff|", "seed_spread"))
        sel = [r for r in rows if r[0] == ang]
        stride = max(1, int(round(a.print_every / (sel[1][1] - sel[0][1])))) if len(sel) > 1 else 1
        for r in sel[::stride]:
            print("%7.2f %12.6f %12.6f %10.2e %12.2e" % (r[1], r[2], r[3], r[4], r[5]))
    print()
    print("summary (window 0 <= t <= %g, floor %.0e):" % (summary[0]["t_end"], a.floor))
    for s in summary:
        yn = lambda b: "yes" if b else "NO"
        print("  theta %s: (A) max|V_p - V_l| of state 0 = %.3g (t = %.2f) <= max seed spread %.3g (t = %.2f): %s"
              % (s["theta"], s["max_diff0"], s["t_max_diff0"], s["max_spread"], s["t_max_spread"], yn(s["ok_a"])))
        print("            (B) ensemble means differ by <= %.3g; largest |mean_p - mean_l| / s.e. = %.2f (t = %.2f) <= %.2f: %s"
              % (s["max_mean_diff"], s["max_z"], s["t_max_z"], s["z_max"], yn(s["ok_b"])))
        print("            (C) rms cross-code difference %.3g vs rms within-code %.3g (ratio %.2f) <= 1.5: %s"
              % (s["rms_cross"], s["rms_within"], s["rms_cross"] / s["rms_within"], yn(s["ok_c"])))
        print("            (D) before the spread first exceeds %.0e (t <= %.2f): largest |V_p - V_l| / spread = %.2g <= 1: %s"
              % (a.pre_level, s["t_pre"], s["ratio_pre"], yn(s["ok_d"])))
        print("            info: first t with |diff| > 1e-3: %.2f (state 0) vs %.2f (seed spread); points above spread + %.0e: "
              "%d of %d (state 0), %d of %d (all states)"
              % (s["t_diff0_above_1e-3"], s["t_spread_above_1e-3"], a.floor, s["flagged0"], s["n_samples0"],
                 s["flagged"], s["n_points"]))
        print("            -> %s" % ("AGREE" if s["agree"] else "DISAGREE"))
        if "project_cpu_s" in s:
            print("    run time per run (%d steps, %d grains, one thread each): project %.1f s wall / %.1f s CPU, "
                  "LAMMPS %.1f s wall / %.1f s CPU (ratio CPU %.2f)"
                  % (s["steps"], a.grains, s["project_wall_s"], s["project_cpu_s"], s["lammps_wall_s"],
                     s["lammps_cpu_s"], s["project_cpu_s"] / s["lammps_cpu_s"]))
    import h5py
    with h5py.File(os.path.join(a.workdir, "project_%s_0.h5" % a.angles[0]), "r") as f:
        print("project code_version: %s" % f.attrs["code_version"])
    print("wrote %s, %s, %s" % (csv, png, summ))
    return 0 if all(s["agree"] for s in summary) else 3


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("render")
    r.add_argument("template")
    r.add_argument("out")
    r.add_argument("assignments", nargs="*")
    sub.add_parser("lammps-vars")
    b = sub.add_parser("beds")
    b.add_argument("settle")
    b.add_argument("outdir")
    b.add_argument("--length", type=float, required=True)
    b.add_argument("--width", type=float, required=True)
    b.add_argument("--members", type=int, default=4)
    b.add_argument("--eps", type=float, default=1e-9)
    c = sub.add_parser("compare")
    c.add_argument("workdir")
    c.add_argument("outdir")
    c.add_argument("--angles", nargs="+", required=True)
    c.add_argument("--members", type=int, default=4)
    c.add_argument("--dt", type=float, default=1e-4)
    c.add_argument("--grains", type=int, default=0)
    c.add_argument("--floor", type=float, default=1e-3)
    c.add_argument("--se-floor", type=float, default=1e-4)
    c.add_argument("--pre-level", type=float, default=1e-4)
    c.add_argument("--print-every", type=float, default=0.25)
    a = ap.parse_args()
    return {"render": cmd_render, "lammps-vars": cmd_lammps_vars, "beds": cmd_beds,
            "compare": cmd_compare}[a.cmd](a) or 0


if __name__ == "__main__":
    sys.exit(main())
