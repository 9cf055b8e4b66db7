#!/usr/bin/python3
"""Run time against error (issue 5): case variants of the study at W = 34, their runs, and
the analysis (CSV, Markdown table, PNG). docs/accuracy.md says how and why.

  accuracy.py spinup  --out DIR     transient of each case, once, to a stationary start state
  accuracy.py run     --out DIR     every variant from that state, one at a time, skipping done
  accuracy.py analyze --out DIR --results RESULTS
"""
import argparse
import json
import math
import os
import pathlib
import subprocess
import sys
import time
import tomllib

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import accuracy_lib as lib  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
T_C = 4.97e-3          # grain/grain collision time (physics.md)
STUDY_DT = 1e-4        # the study's dt, t_c/49.7
SAMPLE_INTERVAL = 0.1
CASES = {
    "theta20": ROOT / "examples/study/w34_h4_theta20.toml",   # dense, slow
    "theta40": ROOT / "examples/study/w34_h4_theta40.toml",   # fast, dilute
}
# The dt validation accepts without run.allow_large_dt: kMaxDtOverCollisionTime (0.15 since
# 2026-12-13, 0.2 when the committed results were made) of the shortest collision time of the
# scene, the tangential half-period 4.5447e-3 (docs/stability.md).
ACCEPTED_DT = 0.15 * 4.54469e-3


def aligned_dt(k):
    """t_c/k rounded so that a whole number of steps makes a sample interval (0.1): every
    variant then samples, and starts its averaging window, at the same times."""
    return SAMPLE_INTERVAL / round(SAMPLE_INTERVAL * k / T_C)


def variants(members):
    """(tag, dt, neighbor_skin, member, short), in the order they run: the seed members and the
    cheap settings of both cases first, the expensive small dt last, so that a study cut
    short still has a noise level and the error of every large dt against t_c/100.

    Member k > 0 starts from the same state with one grain moved by 1e-6 D: chaos makes it
    an independent realisation within a few time units (docs/validation.md: 1e-9 D grows to
    the size of V's fluctuations by t ~ 1.5).

    A neighbour skin only decides how often the list is rebuilt; if the trajectory is
    bit-identical to the default skin's (checked in the analysis on the common time span), its
    error is the default's and only its cost is new, so those runs are short."""
    out = [(f"study_m{k}", STUDY_DT, 0.2, k, False) for k in range(members)]
    out += [("dt_tc5", aligned_dt(5), 0.2, 0, False), ("dt_tc7", aligned_dt(7), 0.2, 0, False),
            ("dt_tc10", aligned_dt(10), 0.2, 0, False), ("dt_tc20", aligned_dt(20), 0.2, 0, False)]
    out += [(f"skin{s:g}", STUDY_DT, s, 0, True) for s in (0.1, 0.2, 0.3, 0.5, 1.0)]
    out += [(f"tc5_skin{s:g}", aligned_dt(5), s, 0, True) for s in (0.1, 0.2, 0.3, 0.5, 1.0)]
    return out




def late_variants():
    return [("dt_tc100", aligned_dt(100), 0.2, 0, False), ("ref_tc200", aligned_dt(200), 0.2, 0, False)]


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_case(path, case):
    lines = []
    for key, value in case.items():
        if not isinstance(value, dict):
            lines.append(f"{key} = {toml_value(value)}")
    for key, value in case.items():
        if isinstance(value, dict):
            plain = {k: v for k, v in value.items() if not isinstance(v, dict)}
            if plain:
                lines.append(f"\n[{key}]")
                lines += [f"{k} = {toml_value(v)}" for k, v in plain.items()]
            for sub, table in value.items():
                if isinstance(table, dict):
                    lines.append(f"\n[{key}.{sub}]")
                    lines += [f"{k} = {toml_value(v)}" for k, v in table.items()]
    path.write_text("\n".join(lines) + "\n")


def load(case):
    with open(CASES[case], "rb") as f:
        return tomllib.load(f)


def demctl(args):
    return pathlib.Path(args.demctl).resolve()


def timed_run(cmd, log):
    """Runs cmd at nice 10 and returns its wall and CPU seconds: the machine is shared, so CPU
    time is the cost that compares across runs; wall time is what a user waits."""
    t0 = time.monotonic()
    load0 = os.getloadavg()[0]
    with open(log, "w") as out:
        p = subprocess.Popen(["nice", "-n", "10"] + [str(c) for c in cmd], stdout=out,
                             stderr=subprocess.STDOUT)
        _, status, ru = os.wait4(p.pid, 0)
    return {"wall_s": time.monotonic() - t0, "cpu_user_s": ru.ru_utime,
            "cpu_sys_s": ru.ru_stime, "exit": os.waitstatus_to_exitcode(status),
            "load_start": load0, "load_end": os.getloadavg()[0]}


def h5_facts(path):
    import h5py
    with h5py.File(path, "r") as f:
        step = f["timeseries/step"]
        return {"steps": int(step[-1]) - int(step[0]), "grains": int(f.attrs["grain_count"]),
                "end": f.attrs["end"].decode() if isinstance(f.attrs["end"], bytes)
                else str(f.attrs["end"])}


def cmd_spinup(args):
    out = pathlib.Path(args.out)
    for case in args.cases:
        d = out / case
        d.mkdir(parents=True, exist_ok=True)
        start = d / "start_m0.txt"
        if start.exists():
            print(f"{case}: spin-up done ({start})")
            continue
        c = load(case)
        # The transient at t_c/10: validation accepts it and it is 5x cheaper than the study's
        # dt; every variant then relaxes to its own stationary state before it is measured.
        c["name"] = f"{case}_spinup"
        c["run"].update(dt=T_C / 10, duration=float(args.spinup_max), stop="until_steady",
                        average_window=float(args.spinup_window), threads=1)
        c["observables"] = {"profile_interval": 0.0}
        write_case(d / "spinup.toml", c)
        print(f"{case}: spin-up, at most {args.spinup_max} time units", flush=True)
        timing = timed_run([demctl(args), "run", d / "spinup.toml", "-o", d / "spinup.h5"],
                           d / "spinup.log")
        timing.update(h5_facts(d / "spinup.h5"))
        (d / "spinup.json").write_text(json.dumps(timing, indent=1))
        subprocess.run([demctl(args), "final-state", d / "spinup.h5", "-o", d / "spinup_final.txt"],
                       check=True)
        perturb(d / "spinup_final.txt", d, args.members, c["scene"]["length"])
        print(f"{case}: {timing}", flush=True)


def perturb(src, d, members, length):
    lines = src.read_text().splitlines()
    grains = [i for i, l in enumerate(lines) if l.strip() and not l.lstrip().startswith("#")]
    for k in range(members):
        out = list(lines)
        if k > 0:
            i = grains[(7919 * k) % len(grains)]
            cols = out[i].split()
            cols[0] = repr((float(cols[0]) + 1e-6) % length)
            out[i] = " ".join(cols)
        (d / f"start_m{k}.txt").write_text("\n".join(out) + "\n")


def cmd_run(args):
    out = pathlib.Path(args.out)
    plan = [(case, v) for case in args.cases for v in variants(args.members)]
    plan += [(case, v) for v in late_variants() for case in args.cases]
    if args.only:
        plan = [(c, v) for c, v in plan if v[0] in args.only]
    for case, (tag, dt, skin, member, short) in plan:
        d = out / case
        done = d / f"{tag}.json"
        if done.exists():
            continue
        c = load(case)
        c["name"] = f"{case}_{tag}"
        relax, window = float(args.relax), float(args.window)
        if short:
            relax, window = float(args.short), float(args.short)
        # Steady by construction at t = relax: tolerance 1 passes any window, one pass needed,
        # the second window of relax/2 ends at relax. The averaging window is then [relax,
        # relax + window] for every variant, profiles included (a cut starts a block there).
        c["run"] = {"dt": dt, "duration": relax + window + 1.0, "seed": 1,
                    "sample_interval": 0.1, "stop": "until_steady", "average_window": window,
                    "threads": 1, "neighbor_skin": skin}
        if dt > ACCEPTED_DT:
            c["run"]["allow_large_dt"] = True
        c["observables"] = {"steady_window": relax / 2, "steady_tolerance": 1.0,
                            "steady_windows": 1, "block_time": min(1.0, window), "profile_interval": 0.0}
        c["initial"] = {"positions": str((d / f"start_m{member}.txt").resolve())}
        write_case(d / f"{tag}.toml", c)
        print(f"{time.strftime('%H:%M:%S')} {case} {tag}: dt {dt:.4g}, skin {skin}, "
              f"member {member}", flush=True)
        timing = timed_run([demctl(args), "run", d / f"{tag}.toml", "-o", d / f"{tag}.h5"],
                           d / f"{tag}.log")
        try:
            timing.update(h5_facts(d / f"{tag}.h5"))
        except OSError as e:
            timing["end"] = f"no result: {e}"
        timing.update(case=case, tag=tag, dt=dt, neighbor_skin=skin, member=member,
                      relax=relax, window=window)
        done.write_text(json.dumps(timing, indent=1))
        print(f"   {timing['wall_s']:.0f} s wall, {timing['cpu_user_s']:.0f} s cpu, "
              f"end {timing.get('end')}", flush=True)


def read_result(path):
    import h5py
    import numpy as np
    with h5py.File(path, "r") as f:
        s = f["summary"].attrs
        p = f["profiles"]
        e = f["energy"]
        w0, w1 = float(s["window_begin"]), float(s["window_end"])
        t = f["timeseries/time"][:]
        i0 = int(np.searchsorted(t, w0 - 1e-9))
        res, grav = e["residual"][:], e["gravity_work"][:]
        diss = (e["dissipated_normal_damping"][:] + e["dissipated_tangential_damping"][:]
                + e["dissipated_sliding"][:])
        return {
            "V_L": float(s["V_L"]), "V_L_stderr": float(s["V_L_stderr"]),
            "V_L_std": float(s["V_L_std"]), "phi_max": float(s["phi_max"]),
            "window": (w0, w1), "regime": str(s["regime"]),
            "dz": float(p.attrs["bin_height"]), "phi": p["phi"][:], "vx": p["vx"][:],
            "z": p["z"][:],
            # The residual accumulated over the averaging window, per unit of the energy
            # gravity fed in there (in a stationary flow all of it is dissipated).
            "residual": float((res[-1] - res[i0]) / (grav[-1] - grav[i0])),
            "residual_total": float(res[-1] / grav[-1]),
            "dissipated": float(diss[-1] - diss[i0]),
        }


def same_trajectory(a_path, b_path):
    """True if two runs have bit-identical V(t) and kinetic energy over their common samples:
    with chaos, any difference in the forces (order of summation included) would show there
    within a time unit."""
    import h5py
    import numpy as np
    with h5py.File(a_path, "r") as a, h5py.File(b_path, "r") as b:
        n = min(len(a["timeseries/time"]), len(b["timeseries/time"]))
        return bool(np.array_equal(a["timeseries/mean_velocity"][:n], b["timeseries/mean_velocity"][:n])
                    and np.array_equal(a["timeseries/kinetic_energy"][:n], b["timeseries/kinetic_energy"][:n]))


METRICS = ("V_L", "phi_l2", "vx_l2", "phi_max")


def errors_against(r, ref):
    return {
        "V_L": abs(r["V_L"] - ref["V_L"]),
        "phi_l2": lib.phi_l2(r["phi"], ref["phi"], r["dz"]),
        "vx_l2": lib.vx_l2(r["vx"], ref["vx"], ref["phi"], r["dz"]),
        "phi_max": abs(r["phi_max"] - ref["phi_max"]),
    }


def noise_of(members):
    return {
        "V_L": lib.pairwise_rms(members, lambda a, b: abs(a["V_L"] - b["V_L"])),
        "phi_l2": lib.pairwise_rms(members, lambda a, b: lib.phi_l2(a["phi"], b["phi"], a["dz"])),
        "vx_l2": lib.pairwise_rms(members, lambda a, b: lib.vx_l2(a["vx"], b["vx"], b["phi"], a["dz"])),
        "phi_max": lib.pairwise_rms(members, lambda a, b: abs(a["phi_max"] - b["phi_max"])),
    }


def cpu(r):
    return r["cpu_user_s"] + r["cpu_sys_s"]


def cmd_analyze(args):
    out = pathlib.Path(args.out)
    results = pathlib.Path(args.results)
    results.mkdir(parents=True, exist_ok=True)
    rows, skins, summary, derived = [], [], {}, []
    for case in args.cases:
        d = out / case
        runs, short = {}, {}
        for j in sorted(d.glob("*.json")):
            if j.name == "spinup.json":
                continue
            t = json.loads(j.read_text())
            if t.get("exit") != 0 or not (d / f"{t['tag']}.h5").exists():
                print(f"{case} {t['tag']}: exit {t.get('exit')}, {t.get('end')}")
                continue
            if "skin" in t["tag"]:
                short[t["tag"]] = t
                continue
            t.update(read_result(d / f"{t['tag']}.h5"))
            runs[t["tag"]] = t
        ref_tag = "ref_tc200" if "ref_tc200" in runs else "dt_tc100"
        if ref_tag not in runs:
            print(f"{case}: no reference run yet")
            continue
        ref = runs[ref_tag]
        members = [runs[k] for k in sorted(runs) if k.startswith("study_m")]
        noise = noise_of(members)
        spin = json.loads((d / "spinup.json").read_text()) if (d / "spinup.json").exists() else {}
        if (d / "spinup.h5").exists():
            import h5py
            with h5py.File(d / "spinup.h5", "r") as f:
                a = f["summary"].attrs
                spin.update({k: float(a[k]) for k in ("tau", "fit_V_L", "V_L", "V_L_std", "phi_max")})
                spin["spinup_end_time"] = float(f["timeseries/time"][-1])
        w0, w1 = ref["window"]
        captured = lib.captured_fraction(spin.get("tau", float("nan")), w0, w1)
        summary[case] = {"noise": noise, "members": len(members), "ref": ref, "ref_tag": ref_tag,
                         "member_V_L": [m["V_L"] for m in members],
                         "member_phi_max": [m["phi_max"] for m in members], "spinup": spin,
                         "captured_fraction": captured}
        for tag, r in sorted(runs.items(), key=lambda kv: (kv[1]["dt"], kv[0])):
            err = errors_against(r, ref)
            if tag == ref_tag:
                err = {k: float("nan") for k in err}
            sim_time = r["window"][1]
            row = {"case": case, "setting": tag, "dt": r["dt"], "dt_over_tc": r["dt"] / T_C,
                   "neighbor_skin": r["neighbor_skin"], "member": r["member"],
                   "wall_s": r["wall_s"], "cpu_s": cpu(r),
                   "cpu_s_per_time_unit": cpu(r) / sim_time,
                   "steps": r["steps"], "grain_steps": r["steps"] * r["grains"],
                   "grain_steps_per_cpu_s": r["steps"] * r["grains"] / cpu(r),
                   "V_L": r["V_L"], "V_L_stderr": r["V_L_stderr"], "phi_max": r["phi_max"],
                   "regime": r["regime"], "energy_residual": r["residual"]}
            for k in METRICS:
                row[f"err_{k}"] = err[k]
                row[f"noise_{k}"] = noise[k]
                row[f"sys_{k}"] = lib.systematic(err[k], noise[k])
                row[f"class_{k}"] = lib.classify(err[k], noise[k]) if tag != ref_tag else "ref"
            row["err_V_L_steady_estimate"] = err["V_L"] / captured
            row["score"] = (lib.score([err[k] for k in METRICS], [noise[k] for k in METRICS])
                            if tag != ref_tag else 1.0)
            rows.append(row)
        # Neighbour skins: short runs, costs relative to the default skin's short run at the
        # same dt, errors those of the long run at that dt when the trajectory is identical.
        for base_tag, prefix in (("study_m0", "skin"), ("dt_tc5", "tc5_skin")):
            base_short = short.get(f"{prefix}0.2")
            if not base_short or base_tag not in runs:
                continue
            for tag, t in sorted(short.items()):
                if not tag.startswith(prefix) or (prefix == "skin" and tag.startswith("tc5")):
                    continue
                identical = same_trajectory(d / f"{tag}.h5", d / f"{base_tag}.h5")
                skins.append({"case": case, "setting": tag, "dt": t["dt"],
                              "dt_over_tc": t["dt"] / T_C, "neighbor_skin": t["neighbor_skin"],
                              "cpu_s": cpu(t), "relative_cost": cpu(t) / cpu(base_short),
                              "grain_steps_per_cpu_s": t["steps"] * t["grains"] / cpu(t),
                              "identical_trajectory": int(identical)})
                if identical and t["neighbor_skin"] != 0.2:
                    # The long run at this dt with this skin would be the same trajectory, so
                    # the same errors, at the cost scaled by the short runs' ratio.
                    base_row = next(r for r in rows if r["case"] == case and r["setting"] == base_tag)
                    row = dict(base_row)
                    factor = cpu(t) / cpu(base_short)
                    row.update(setting=f"{base_tag}+skin{t['neighbor_skin']:g}",
                               neighbor_skin=t["neighbor_skin"], derived=1,
                               wall_s=float("nan"), cpu_s=base_row["cpu_s"] * factor,
                               cpu_s_per_time_unit=base_row["cpu_s_per_time_unit"] * factor,
                               grain_steps_per_cpu_s=base_row["grain_steps_per_cpu_s"] / factor)
                    derived.append(row)
    for r in rows:
        r.setdefault("derived", 0)
    rows += derived
    if not rows:
        return
    for case in summary:
        idx = [i for i, r in enumerate(rows) if r["case"] == case]
        front = lib.pareto_front([rows[i]["cpu_s_per_time_unit"] for i in idx],
                                 [rows[i]["score"] for i in idx])
        for k, i in enumerate(idx):
            rows[i]["pareto"] = int(k in front)
        series = [rows[i] for i in idx if rows[i]["member"] == 0 and not rows[i]["derived"]]
        summary[case]["largest_accurate_dt"] = lib.largest_accurate(
            [r["dt"] for r in series], [r["score"] for r in series])
    write_csv(results / "accuracy.csv", rows)
    if skins:
        write_csv(results / "skin.csv", skins)
    write_markdown(results / "accuracy.md", rows, summary, skins)
    plot(results / "accuracy.png", rows, summary)
    (results / "summary.json").write_text(json.dumps(
        {c: {k: v for k, v in s.items() if k != "ref"} for c, s in summary.items()}, indent=1,
        default=str))
    for case, s in summary.items():
        print(case, "noise", s["noise"], "largest dt within noise", s.get("largest_accurate_dt"))


def write_csv(path, rows):
    import csv
    keys = list(rows[0].keys())
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def fmt(x, digits=3):
    return "—" if not (isinstance(x, (int, float)) and math.isfinite(x)) else f"{x:.{digits}g}"


def write_markdown(path, rows, summary, skins):
    mark = {"error": " **E**", "noise": "", "?": " ?", "ref": ""}
    lines = []
    for case, s in summary.items():
        n = s["noise"]
        lines.append(f"### {case}\n")
        lines.append(f"Reference: {s['ref_tag']} (dt = {s['ref']['dt']:.4g}), V_L = {s['ref']['V_L']:.4f} "
                     f"(+- {s['ref']['V_L_stderr']:.4f} block standard error), "
                     f"phi_max = {s['ref']['phi_max']:.4f}, regime {s['ref']['regime']}. "
                     f"Noise (rms between {s['members']} members at dt = 1e-4): "
                     f"V_L {fmt(n['V_L'])}, phi L2 {fmt(n['phi_l2'])}, v_x L2 {fmt(n['vx_l2'])}, "
                     f"phi_max {fmt(n['phi_max'])}. **E**: beyond {lib.NOISE_FACTOR:g} noise levels. "
                     f"Transient time constant tau = {s['spinup'].get('tau', float('nan')):.1f}: "
                     f"the window shows {s['captured_fraction']:.2f} of a change of V_L "
                     f"(column 'V_L steady est.' = err V_L / {s['captured_fraction']:.2f}).\n")
        lines.append("| setting | dt/t_c | skin | CPU s | CPU s / time unit | grain-steps | V_L | "
                     "err V_L | V_L steady est. | err phi L2 | err v_x L2 | err phi_max | energy residual | "
                     "score | Pareto |")
        lines.append("|" + "---|" * 15)
        for r in rows:
            if r["case"] != case:
                continue
            lines.append(
                f"| {r['setting']}{' (derived)' if r['derived'] else ''} | {r['dt_over_tc']:.4f} | {r['neighbor_skin']:g} | "
                f"{r['cpu_s']:.0f} | {r['cpu_s_per_time_unit']:.1f} | {r['grain_steps']:.3g} | "
                f"{r['V_L']:.4f} | "
                + fmt(r["err_V_L"]) + mark[r["class_V_L"]] + " | "
                + fmt(r["err_V_L_steady_estimate"]) + " | "
                + " | ".join(fmt(r[f"err_{k}"]) + mark[r[f"class_{k}"]]
                             for k in ("phi_l2", "vx_l2", "phi_max"))
                + f" | {r['energy_residual']:.2e} | {r['score']:.2f} | "
                f"{'yes' if r['pareto'] else ''} |")
        lines.append("")
    if skins:
        lines.append("### Neighbour skin (short runs; cost relative to skin 0.2 at the same dt)\n")
        lines.append("| case | setting | dt/t_c | skin | relative CPU cost | grain-steps / CPU s | "
                     "trajectory bit-identical to skin 0.2 |")
        lines.append("|" + "---|" * 7)
        for r in skins:
            lines.append(f"| {r['case']} | {r['setting']} | {r['dt_over_tc']:.4f} | "
                         f"{r['neighbor_skin']:g} | {r['relative_cost']:.3f} | "
                         f"{r['grain_steps_per_cpu_s']:.3g} | "
                         f"{'yes' if r['identical_trajectory'] else 'no'} |")
        lines.append("")
    path.write_text("\n".join(lines))


def plot(path, rows, summary):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    metrics = [("err_V_L", "noise_V_L", "|V_L - V_L,ref| (sqrt(gD))"),
               ("err_phi_l2", "noise_phi_l2", "phi(z): relative L2"),
               ("err_vx_l2", "noise_vx_l2", "v_x(z): relative L2"),
               ("err_phi_max", "noise_phi_max", "|phi_max - ref|"),
               ("energy_residual", None, "|energy residual| / gravity work")]
    cases = list(summary)
    fig, axes = plt.subplots(len(cases), len(metrics), figsize=(4.2 * len(metrics), 3.8 * len(cases)),
                             squeeze=False)
    for ci, case in enumerate(cases):
        rs = [r for r in rows if r["case"] == case and r["setting"] != summary[case]["ref_tag"]]
        for mi, (key, nkey, label) in enumerate(metrics):
            ax = axes[ci][mi]
            x = [r["cpu_s_per_time_unit"] for r in rs]
            y = [abs(r[key]) for r in rs]
            if nkey:
                thr = lib.NOISE_FACTOR * rs[0][nkey]
                ax.axhspan(1e-12, thr, color="0.9", zorder=0,
                           label=f"within {lib.NOISE_FACTOR:g} noise levels")
                front = lib.pareto_front(x, [max(v, thr) for v in y])
            else:
                front = lib.pareto_front(x, y)
            for i, r in enumerate(rs):
                colour = "C0" if r["neighbor_skin"] == 0.2 else "C2"
                if r["setting"].startswith("study_m") and not r["derived"]:
                    colour = "C1"
                ax.scatter(x[i], max(y[i], 1e-12), c=colour, s=60 if i in front else 25,
                           edgecolors="k" if i in front else "none", zorder=3)
                ax.annotate(r["setting"].replace("dt_", "").replace("study_", "").replace("+skin", " s"), (x[i], max(y[i], 1e-12)),
                            fontsize=6, xytext=(3, 3), textcoords="offset points")
            fx = sorted((x[i], max(y[i], thr) if nkey else y[i]) for i in front)
            ax.plot([p[0] for p in fx], [p[1] for p in fx], "k--", lw=0.8, label="Pareto front")
            ax.set_xscale("log")
            ax.set_yscale("log")
            pos = [v for v in y if v > 0]
            if pos:
                ax.set_ylim(min(pos + ([thr] if nkey else [])) / 3, max(pos) * 3)
            ax.set_xlabel("CPU s per simulated time unit")
            ax.set_title(f"{case}: {label}", fontsize=9)
            if ci == 0 and mi == 0:
                ax.legend(fontsize=7)
    fig.suptitle("Run time against error (blue: dt series, orange: seed members at dt = 1e-4, "
                 "green: same dt with another neighbour skin, cost from the skin runs; "
                 "ringed: Pareto-optimal; grey: within 3 noise levels)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=["spinup", "run", "analyze", "plan"])
    ap.add_argument("--out", default="/work/accuracy-runs")
    ap.add_argument("--results", default=str(ROOT / "bench/accuracy/results"))
    ap.add_argument("--demctl", default=str(ROOT / "build-accuracy/client/demctl"))
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    ap.add_argument("--members", type=int, default=6)
    ap.add_argument("--relax", type=float, default=8)
    ap.add_argument("--window", type=float, default=12)
    ap.add_argument("--spinup-max", type=float, default=300)
    ap.add_argument("--spinup-window", type=float, default=5)
    ap.add_argument("--short", type=float, default=5,
                    help="relax and window of the neighbour-skin runs")
    ap.add_argument("--only", nargs="*")
    args = ap.parse_args()
    if args.command == "plan":
        for v in variants(args.members) + late_variants():
            print(*v)
    else:
        {"spinup": cmd_spinup, "run": cmd_run, "analyze": cmd_analyze}[args.command](args)


if __name__ == "__main__":
    main()
