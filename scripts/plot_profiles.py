#!/usr/bin/python3
"""Height profiles of several result files on one pair of axes: v_x(z) and phi(z) at the
channel centre, one curve per case, labelled by its inclination and holdup.

    /usr/bin/python3 scripts/plot_profiles.py RESULT.h5 [RESULT.h5 ...] -o OUTPUT.png

Needs python3-h5py, python3-numpy, python3-matplotlib.
"""
import argparse
import json

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def label(f, path):
    try:
        case = json.loads(f.attrs["case"])
        scene = case.get("scene", {})
        return f"theta = {scene.get('inclination_deg', '?')} deg, H~ = {scene.get('holdup', '?')}"
    except (KeyError, ValueError, TypeError):
        return path


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+")
    parser.add_argument("-o", "--output", required=True)
    args = parser.parse_args()
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 5.5), sharey=True)
    top = 1.0
    for path in args.results:
        with h5py.File(path, "r") as f:
            if "profiles" not in f:
                print(f"{path}: no /profiles, skipped")
                continue
            p = f["profiles"]
            z, vx, phi = p["z"][:], p["vx"][:], p["phi"][:]
            name = label(f, path)
            a.plot(vx, z, label=name)
            b.plot(phi, z, label=name)
            dense = np.nonzero(phi > 1e-3)[0]
            if dense.size:
                top = max(top, z[dense.max()] + 1)
    a.set_xlabel("v_x at the centre  [sqrt(gD)]")
    a.set_ylabel("height z  [D]")
    b.set_xlabel("volume fraction phi at the centre")
    a.set_ylim(0, top)
    a.legend(fontsize=7)
    a.grid(alpha=0.3)
    b.grid(alpha=0.3)
    fig.suptitle("Height profiles at the channel centre (|y - W/2| <= 2 D), stationary window")
    fig.tight_layout()
    fig.savefig(args.output, dpi=130)
    print(args.output)


if __name__ == "__main__":
    main()
