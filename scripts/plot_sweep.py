#!/usr/bin/python3
"""Figures of a sweep (the summary.csv that `demctl sweep` writes): phi_max against theta for
each holdup, the phase diagram of regimes in the (theta, H~) plane, and V_L / H~^(1/4) against
sin(theta) with the straight line A sin(theta) + B fitted to it (coefficients with their
standard errors, printed and written in the figure), over all holdups and for each holdup
alone (whether the holdups fall on one line).

    /usr/bin/python3 scripts/plot_sweep.py SUMMARY.csv [-o OUTPUT_PREFIX] [--width W]
                                           [--velocity window|fit]

writes OUTPUT_PREFIX_phi_max.png, _regimes.png, _velocity.png and _fit.json (the prefix
defaults to the CSV's path without .csv). Only SUCCEEDED rows with a V_L are used; --width
keeps the rows of one gap. --velocity: V_L is the window mean (`V_L`, error `V_L_stderr`:
default) or the fit of V(t) = V_L (1 - exp(-t/tau)) (`fit_V_L`, error `fit_V_L_error`), the
better estimate when the window still sits on the transient's tail (docs/reproduction.md).
Needs python3-numpy and python3-matplotlib.
"""
import argparse
import csv
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

REGIME_MARKERS = {"unidirectional": ("o", "tab:blue"), "rolls": ("s", "tab:orange"),
                  "supported": ("^", "tab:red")}


def number(row, key):
    try:
        return float(row.get(key, ""))
    except ValueError:
        return math.nan


def load(path, width):
    rows = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row.get("state") != "SUCCEEDED" or not math.isfinite(number(row, "V_L")):
                continue
            if width is not None and number(row, "width") != width:
                continue
            rows.append(row)
    return rows


def fit_line(x, y, sigma=None):
    """Least squares y = A x + B (weights 1/sigma if given); A, B and their standard errors,
    scaled by the scatter of the points about the line (it exceeds the error bars when the
    cases differ in more than theta)."""
    x, y = np.asarray(x), np.asarray(y)
    if len(x) < 3:
        a, b = np.polyfit(x, y, 1)
        return a, b, math.nan, math.nan
    w = None if sigma is None else 1 / np.asarray(sigma)
    (a, b), covariance = np.polyfit(x, y, 1, w=w, cov=True)
    return a, b, math.sqrt(covariance[0, 0]), math.sqrt(covariance[1, 1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("summary")
    parser.add_argument("-o", "--output", help="prefix of the output files")
    parser.add_argument("--width", type=float, help="only the cases of this gap W")
    parser.add_argument("--velocity", choices=("window", "fit"), default="window",
                        help="V_L from the window mean (default) or from the fit of V(t)")
    args = parser.parse_args()
    value_key, error_key = ("V_L", "V_L_stderr") if args.velocity == "window" else \
        ("fit_V_L", "fit_V_L_error")
    prefix = args.output or os.path.splitext(args.summary)[0]
    rows = load(args.summary, args.width)
    if not rows:
        sys.exit(f"{args.summary}: no SUCCEEDED case with a V_L")
    holdups = sorted({number(r, "holdup") for r in rows})
    widths = sorted({number(r, "width") for r in rows})
    gap = ", ".join(f"W = {w:g} D" for w in widths)

    # phi_max against theta, one line per holdup.
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for h in holdups:
        sel = sorted((r for r in rows if number(r, "holdup") == h),
                     key=lambda r: number(r, "inclination_deg"))
        ax.plot([number(r, "inclination_deg") for r in sel], [number(r, "phi_max") for r in sel],
                "o-", label=f"H~ = {h:g}")
    ax.set_xlabel("inclination theta (degrees)")
    ax.set_ylabel("phi_max (largest volume fraction of phi(z))")
    ax.set_title(f"Maximum volume fraction, {gap}")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(prefix + "_phi_max.png", dpi=130)
    plt.close(fig)

    # Phase diagram of regimes.
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for regime, (marker, colour) in REGIME_MARKERS.items():
        sel = [r for r in rows if r.get("regime") == regime]
        ax.scatter([number(r, "inclination_deg") for r in sel], [number(r, "holdup") for r in sel],
                   marker=marker, c=colour, s=70, label=regime)
    ax.set_xlabel("inclination theta (degrees)")
    ax.set_ylabel("mass holdup H~ (D)")
    ax.set_title(f"Flow regimes, {gap}")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(prefix + "_regimes.png", dpi=130)
    plt.close(fig)

    # Rescaled limit velocity against sin(theta), with the fitted line.
    x = np.array([math.sin(math.radians(number(r, "inclination_deg"))) for r in rows])
    h = np.array([number(r, "holdup") for r in rows])
    y = np.array([number(r, value_key) for r in rows]) / h ** 0.25
    err = np.array([number(r, error_key) for r in rows]) / h ** 0.25
    if not np.all(np.isfinite(y)):
        sys.exit(f"{args.summary}: a SUCCEEDED case has no {value_key}")
    sigma = err if np.all(np.isfinite(err)) and np.all(err > 0) else None
    a, b, da, db = fit_line(x, y, sigma)
    # The same line for each holdup alone: one line for all holds if these agree.
    per_holdup = {}
    for hv in holdups:
        m = h == hv
        if m.sum() >= 2:
            ah, bh, dah, dbh = fit_line(x[m], y[m], None if sigma is None else sigma[m])
            per_holdup[f"{hv:g}"] = {"A": ah, "A_error": dah, "B": bh, "B_error": dbh,
                                     "cases": int(m.sum())}
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for hv in holdups:
        m = h == hv
        bars = ax.errorbar(x[m], y[m], yerr=None if sigma is None else err[m], fmt="o",
                           capsize=3, label=f"H~ = {hv:g}")
        if f"{hv:g}" in per_holdup:
            line = per_holdup[f"{hv:g}"]
            xs_h = np.linspace(x[m].min(), x[m].max(), 20)
            ax.plot(xs_h, line["A"] * xs_h + line["B"], ":", color=bars[0].get_color(),
                    linewidth=1)
    xs = np.linspace(x.min(), x.max(), 50)
    ax.plot(xs, a * xs + b, "k--", label=f"A sin(theta) + B: A = {a:.2f} ± {da:.2f}, "
                                          f"B = {b:.2f} ± {db:.2f}")
    ax.set_xlabel("sin(theta)")
    ax.set_ylabel(f"{value_key} / H~^(1/4)  (sqrt(gD) / D^(1/4))")
    ax.set_title(f"Rescaled limit velocity, {gap}")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(prefix + "_velocity.png", dpi=130)
    plt.close(fig)

    fit = {"A": a, "A_error": da, "B": b, "B_error": db, "cases": len(rows), "widths": widths,
           "velocity": value_key, "weighted_by": error_key if sigma is not None else None,
           "per_holdup": per_holdup}
    with open(prefix + "_fit.json", "w") as f:
        json.dump(fit, f, indent=2)
    print(f"V_L / H~^(1/4) = A sin(theta) + B: A = {a:.4f} ± {da:.4f}, B = {b:.4f} ± {db:.4f} "
          f"({len(rows)} cases, {value_key})")
    for hv, line in per_holdup.items():
        print(f"  H~ = {hv}: A = {line['A']:.4f} ± {line['A_error']:.4f}, "
              f"B = {line['B']:.4f} ± {line['B_error']:.4f} ({line['cases']} cases)")
    for suffix in ("_phi_max.png", "_regimes.png", "_velocity.png", "_fit.json"):
        print(prefix + suffix)


if __name__ == "__main__":
    main()
