#!/usr/bin/python3
"""merge_summaries.py on three small tables: a rerun of a case replaces its first run, a new
case is added, a failed row is dropped, a column only one table has is kept (empty elsewhere),
and each row names the file it came from."""
import csv
import os
import subprocess
import sys
import tempfile

script = sys.argv[1]
HEADER = ["name", "job", "state", "width", "length", "holdup", "inclination_deg", "V_L"]


def table(folder, name, rows, extra=None):
    path = os.path.join(folder, name)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(HEADER + ([extra] if extra else []))
        for row in rows:
            w.writerow(row)
    return path


with tempfile.TemporaryDirectory() as folder:
    base = table(folder, "base.csv", [
        ["a20", "jobs/1", "SUCCEEDED", 34, 20, 4, 20, 7.9],
        ["a30", "jobs/2", "SUCCEEDED", 34, 20, 4, 30, 21.4],
        ["a40", "jobs/3", "FAILED", 34, 20, 4, 40, ""]])
    fine = table(folder, "fine.csv", [["a27.5", "jobs/4", "SUCCEEDED", 34, 20, 4, 27.5, 17.2]])
    rerun = table(folder, "rerun.csv", [["a30_duration500", "jobs/5", "SUCCEEDED", 34, 20, 4,
                                         "30.0", 21.9, 1]], extra="steady")
    out_path = os.path.join(folder, "merged.csv")
    out = subprocess.run([sys.executable, script, base, fine, rerun, "-o", out_path],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "a30_duration500 (" in out.stdout and "replaces a30 (" in out.stdout, out.stdout
    rows = list(csv.DictReader(open(out_path)))
    assert [r["name"] for r in rows] == ["a20", "a27.5", "a30_duration500"], rows
    assert rows[2]["V_L"] == "21.9" and rows[2]["steady"] == "1", rows[2]
    assert rows[0]["steady"] == "" and rows[0]["source"] == base, rows[0]
    assert rows[1]["source"] == fine and rows[2]["source"] == rerun, rows

    missing = subprocess.run([sys.executable, script, base, os.path.join(folder, "none.csv"),
                              "-o", out_path], capture_output=True, text=True)
    assert missing.returncode != 0 and "none.csv" in missing.stderr, missing
print("ok")
