#!/usr/bin/python3
"""plot_sweep.py on a synthetic sweep whose answer is known: V_L / H~^(1/4) = 3 sin(theta) + 0.5
exactly, so the fit must return A = 3 and B = 0.5 for all holdups and for each, and every figure
must be written; the fitted velocities (fit_V_L) follow a line of their own per holdup,
2 sin(theta) + 0.1 H~, which --velocity fit must return holdup by holdup."""
import csv
import json
import math
import os
import subprocess
import sys
import tempfile

script = sys.argv[1]
with tempfile.TemporaryDirectory() as folder:
    summary = os.path.join(folder, "summary.csv")
    with open(summary, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["name", "job", "state", "width", "length", "holdup", "inclination_deg",
                    "V_L", "V_L_stderr", "fit_V_L", "fit_V_L_error", "phi_max", "regime"])
        for h in (4, 6, 8):
            for theta in (20, 30, 40, 50):
                v = (3 * math.sin(math.radians(theta)) + 0.5) * h ** 0.25
                regime = "unidirectional" if theta < 30 else "rolls" if theta < 45 else "supported"
                fit_v = (2 * math.sin(math.radians(theta)) + 0.1 * h) * h ** 0.25
                w.writerow([f"h{h}t{theta}", "jobs/x", "SUCCEEDED", 34, 20, h, theta, v, 0.01,
                            fit_v, 0.002 * (1 + theta % 3), 0.6 - 0.004 * theta, regime])
        w.writerow(["bad", "jobs/y", "FAILED", 34, 20, 4, 25, "", "", "", "", "", ""])
    out = subprocess.run([sys.executable, script, summary], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    fit = json.load(open(os.path.join(folder, "summary_fit.json")))
    assert abs(fit["A"] - 3) < 1e-9 and abs(fit["B"] - 0.5) < 1e-9, fit
    assert fit["cases"] == 12, fit
    assert fit["velocity"] == "V_L", fit
    for h in ("4", "6", "8"):
        line = fit["per_holdup"][h]
        assert abs(line["A"] - 3) < 1e-9 and abs(line["B"] - 0.5) < 1e-9, (h, line)
    out = subprocess.run([sys.executable, script, summary, "--velocity", "fit", "-o",
                          os.path.join(folder, "fitted")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    fitted = json.load(open(os.path.join(folder, "fitted_fit.json")))
    assert fitted["velocity"] == "fit_V_L" and fitted["weighted_by"] == "fit_V_L_error", fitted
    for h in (4, 6, 8):
        line = fitted["per_holdup"][str(h)]
        assert abs(line["A"] - 2) < 1e-9 and abs(line["B"] - 0.1 * h) < 1e-9, (h, line)
        assert line["cases"] == 4, line
    # Three parallel lines are not one: the common B lies between theirs.
    assert 0.4 < fitted["B"] < 0.8, fitted
    for suffix in ("_phi_max.png", "_regimes.png", "_velocity.png"):
        path = os.path.join(folder, "summary" + suffix)
        assert os.path.getsize(path) > 10000, path
print("plot_sweep: fit A = 3, B = 0.5 recovered; figures written")
