#!/usr/bin/python3
"""Figures of one result file (docs/result-file.md): V(t) with its fit, v_x(z) and phi(z),
and the (y, z) maps of phi and v_x with the streamlines of the secondary flow (v_y, v_z).

    /usr/bin/python3 scripts/plot_result.py RESULT.h5 [-o OUTPUT_PREFIX]

writes OUTPUT_PREFIX_velocity.png, _profiles.png, _maps.png (the prefix defaults to the
result file's path without .h5). Needs python3-h5py, python3-numpy, python3-matplotlib.
"""
import argparse
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def attr(group, name, default=np.nan):
    value = group.attrs.get(name, default)
    return value.decode() if isinstance(value, bytes) else value


def plot_velocity(f, out):
    t = f["timeseries/time"][:]
    v = f["timeseries/mean_velocity"][:, 0]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(t, v, lw=0.8, label="V(t) = <v_x>")
    if "summary" in f:
        s = f["summary"]
        vl, tau = attr(s, "fit_V_L"), attr(s, "tau")
        if attr(s, "fit_ok", 0) and np.isfinite(vl) and np.isfinite(tau):
            ax.plot(t, vl * (1 - np.exp(-t / tau)), "k--", lw=1,
                    label=f"fit V_L (1 - exp(-t/tau)): V_L = {vl:.3f} ± {attr(s, 'fit_V_L_error'):.3f}, "
                          f"tau = {tau:.1f} ± {attr(s, 'tau_error'):.1f}")
        b, e = attr(s, "window_begin"), attr(s, "window_end")
        mean, std = attr(s, "V_L"), attr(s, "V_L_std")
        ax.axvspan(b, e, color="tab:orange", alpha=0.15,
                   label=f"averaging window: V_L = {mean:.3f} ± {std:.3f} (std), "
                         f"± {attr(s, 'V_L_stderr'):.3f} (s.e.)")
        if attr(s, "steady", 0):
            ax.axvline(attr(s, "t_steady"), color="tab:orange", lw=1,
                       label=f"t_steady = {attr(s, 't_steady'):.1f}")
    ax.set_xlabel("t  [sqrt(D/g)]")
    ax.set_ylabel("V  [sqrt(gD)]")
    ax.set_title(f"Mean velocity (end: {attr(f, 'end', '?')})")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def plot_profiles(f, out):
    p = f["profiles"]
    z = p["z"][:]
    fig, (a, b) = plt.subplots(1, 2, figsize=(8, 5), sharey=True)
    a.plot(p["vx"][:], z, label="centre |y - W/2| <= 2 D")
    a.plot(p["full_width/vx"][:], z, "--", label="full width")
    a.set_xlabel("v_x  [sqrt(gD)]")
    a.set_ylabel("z  [D]")
    a.legend(fontsize=8)
    b.plot(p["phi"][:], z, label="centre")
    b.plot(p["full_width/phi"][:], z, "--", label="full width")
    b.set_xlabel("volume fraction phi")
    b.legend(fontsize=8)
    top = z[np.nonzero(p["full_width/phi"][:] > 1e-3)[0].max()] + 1 if np.any(p["full_width/phi"][:] > 1e-3) else z[-1]
    a.set_ylim(0, top)
    title = "Height profiles"
    if "summary" in f:
        s = f["summary"]
        title += f" (phi_max = {attr(s, 'phi_max'):.3f}, regime: {attr(s, 'regime', '?')})"
    fig.suptitle(title + f"\naveraged over t in [{attr(p, 'window_begin'):.1f}, {attr(p, 'window_end'):.1f}]", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def plot_maps(f, out):
    m = f["maps"]
    y, z = m["y"][:], m["z"][:]
    phi, vx = m["phi"][:], m["vx"][:]
    vy, vz = np.nan_to_num(m["vy"][:]), np.nan_to_num(m["vz"][:])
    rows = np.nonzero(phi.max(axis=1) > 1e-3)[0]
    top = rows.max() + 2 if rows.size else len(z)
    z, phi, vx, vy, vz = z[:top], phi[:top], vx[:top], vy[:top], vz[:top]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.8))
    extent = [y[0] - 0.5 * attr(m, "bin"), y[-1] + 0.5 * attr(m, "bin"), 0, z[-1] + 0.5 * attr(m, "bin")]
    im = a.imshow(phi, origin="lower", extent=extent, aspect="equal", cmap="viridis")
    fig.colorbar(im, ax=a, label="phi")
    if len(y) > 1 and len(z) > 1:
        speed = np.hypot(vy, vz)
        a.streamplot(y, z, vy, vz, color="w", density=1.2, linewidth=0.6 + 2 * speed / (speed.max() + 1e-12))
    a.set_title("phi(y, z) and streamlines of (v_y, v_z)", fontsize=10)
    a.set_xlabel("y  [D]")
    a.set_ylabel("z  [D]")
    im = b.imshow(vx, origin="lower", extent=extent, aspect="equal", cmap="magma")
    fig.colorbar(im, ax=b, label="v_x  [sqrt(gD)]")
    b.set_title("v_x(y, z)", fontsize=10)
    b.set_xlabel("y  [D]")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("result")
    parser.add_argument("-o", "--output", help="prefix of the PNG files")
    args = parser.parse_args(argv)
    prefix = args.output or os.path.splitext(args.result)[0]
    written = []
    with h5py.File(args.result, "r") as f:
        plot_velocity(f, prefix + "_velocity.png")
        written.append(prefix + "_velocity.png")
        if "profiles" in f:
            plot_profiles(f, prefix + "_profiles.png")
            written.append(prefix + "_profiles.png")
        if "maps" in f:
            plot_maps(f, prefix + "_maps.png")
            written.append(prefix + "_maps.png")
    for w in written:
        print(w)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
