#!/usr/bin/python3
"""Conversion of the study's contact parameters (restitution form) to the explicit
form taken by LAMMPS' pair gran/hooke/history and fix wall/gran hooke/history.

Reproduce the table:   /usr/bin/python3 bench/peers/materials.py

Reduced units: D = m = g = 1 (see /work/shared/physics.md).

Restitution form (per pair of materials): k_n, e_n, e_t, mu, and the effective mass
m_eff = m_i m_j / (m_i + m_j) (= m/2 for two grains, = m for a grain and a wall).

Explicit form, as LAMMPS takes it (damping coefficients PER UNIT EFFECTIVE MASS, i.e.
LAMMPS multiplies gamma by m_eff of each pair; k_t in force/distance units):

    zeta            = -ln e_n / sqrt(pi^2 + ln^2 e_n)
    gamma_n / m_eff = 2 zeta sqrt(k_n / m_eff)                      [1/time]
    t_c             = sqrt(m_eff (pi^2 + ln^2 e_n) / k_n)           [time]
    k_t             = (2/7) k_n (pi^2 + ln^2 e_t) / (pi^2 + ln^2 e_n)  [force/distance]
    gamma_t / m_eff = -(4/7) ln(e_t) / t_c                          [1/time]

The tangential pair is chosen so that a sticking contact (tangential effective mass
(2/7) m_eff for spheres) oscillates with the same duration t_c and restitution e_t.
"""
import math
import sys

# The study's materials (physics.md, "Contact law").
STUDY = {
    "grain_grain": dict(k_n=2.0e5, e_n=0.972, e_t=0.25, mu=0.33, m_eff=0.5),
    "grain_wall": dict(k_n=2.0e5, e_n=0.8, e_t=0.35, mu=0.596, m_eff=1.0),
}


def explicit_from_restitution(k_n, e_n, e_t, mu, m_eff):
    """Return a dict with the explicit (LAMMPS) parameters and derived quantities.

    Keys: k_n, gamma_n, k_t, gamma_t, mu  (gamma_* per unit effective mass, LAMMPS form),
          gamma_n_phys, gamma_t_phys      (force per velocity: gamma * m_eff),
          t_c, zeta_n, m_eff.
    """
    if not (0.0 < e_n <= 1.0 and 0.0 < e_t <= 1.0):
        raise ValueError("restitution coefficients must be in (0, 1]")
    ln_n = math.log(e_n)
    ln_t = math.log(e_t)
    pi2 = math.pi ** 2
    zeta_n = -ln_n / math.sqrt(pi2 + ln_n ** 2)
    gamma_n = 2.0 * zeta_n * math.sqrt(k_n / m_eff)
    t_c = math.sqrt(m_eff * (pi2 + ln_n ** 2) / k_n)
    k_t = (2.0 / 7.0) * k_n * (pi2 + ln_t ** 2) / (pi2 + ln_n ** 2)
    gamma_t = -(4.0 / 7.0) * ln_t / t_c
    return dict(k_n=k_n, gamma_n=gamma_n, k_t=k_t, gamma_t=gamma_t, mu=mu,
                gamma_n_phys=gamma_n * m_eff, gamma_t_phys=gamma_t * m_eff,
                t_c=t_c, zeta_n=zeta_n, m_eff=m_eff)


def study_explicit():
    """Explicit parameters of the study's grain/grain and grain/wall contacts."""
    return {name: explicit_from_restitution(**p) for name, p in STUDY.items()}


def lammps_args(p):
    """The 'Kn Kt gamma_n gamma_t xmu' argument string for LAMMPS (dampflag appended by caller)."""
    return "%.17g %.17g %.17g %.17g %.17g" % (p["k_n"], p["k_t"], p["gamma_n"], p["gamma_t"], p["mu"])


def main():
    print("# reproduce: /usr/bin/python3 bench/peers/materials.py")
    ex = study_explicit()
    cols = ["k_n", "gamma_n", "k_t", "gamma_t", "mu", "t_c", "zeta_n", "m_eff",
            "gamma_n_phys", "gamma_t_phys"]
    print("%-12s" % "pair" + "".join("%16s" % c for c in cols))
    for name, p in ex.items():
        print("%-12s" % name + "".join("%16.8g" % p[c] for c in cols))
    print()
    print("# gamma_n, gamma_t: per unit effective mass [1/time], as LAMMPS takes them;")
    print("# *_phys = gamma * m_eff [force/velocity], as physics.md writes them.")
    print("# explicit form (k_n gamma_n k_t gamma_t mu), as crosscheck.py gives it to both codes:")
    for name, p in ex.items():
        flag = "--gg" if name == "grain_grain" else "--gw"
        print("  %s %.10g %.10g %.10g %.10g %.10g" % (flag, p["k_n"], p["gamma_n"], p["k_t"],
                                                    p["gamma_t"], p["mu"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
