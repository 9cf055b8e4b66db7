#!/usr/bin/python3
"""plot_sweep.py on a synthetic sweep whose answer is known: V_L / H~^(1/4) = 3 sin(theta) + 0.5
exactly, so the fit must return A = 3 and B = 0.5, and every figure must be written."""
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
                    "V_L", "V_L_stderr", "phi_max", "regime"])
        for h in (4, 6, 8):
            for theta in (20, 30, 40, 50):
                v = (3 * math.sin(math.radians(theta)) + 0.5) * h ** 0.25
                regime = "unidirectional" if theta < 30 else "rolls" if theta < 45 else "supported"
                w.writerow([f"h{h}t{theta}", "jobs/x", "SUCCEEDED", 34, 20, h, theta, v, 0.01,
                            0.6 - 0.004 * theta, regime])
        w.writerow(["bad", "jobs/y", "FAILED", 34, 20, 4, 25, "", "", "", ""])
    out = subprocess.run([sys.executable, script, summary], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    fit = json.load(open(os.path.join(folder, "summary_fit.json")))
    assert abs(fit["A"] - 3) < 1e-9 and abs(fit["B"] - 0.5) < 1e-9, fit
    assert fit["cases"] == 12, fit
    for suffix in ("_phi_max.png", "_regimes.png", "_velocity.png"):
        path = os.path.join(folder, "summary" + suffix)
        assert os.path.getsize(path) > 10000, path
print("plot_sweep: fit A = 3, B = 0.5 recovered; figures written")
