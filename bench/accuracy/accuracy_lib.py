"""The analysis of the run-time-against-error benchmark, kept free of I/O so that
tests/accuracy can check it on synthetic data with known answers."""
import math

import numpy as np

# An error is called an error only beyond this many noise levels. The noise level of a metric
# is the rms of the same metric between two members that differ only by chaos, i.e. the
# standard deviation of a difference of two runs, which is what an error against the
# reference also is. 3 of them: 0.3 % false alarms per metric for Gaussian fluctuations
# (2 would give 4.6 %, about one false alarm per table of 6 settings x 4 metrics), and the
# noise level itself comes from a handful of members, so it is uncertain by ~30 %.
NOISE_FACTOR = 3.0


def padded(a, n):
    """A profile extended with zeros to n bins: bins above the highest grain ever seen are
    empty, and a run whose grains flew higher simply has more bins."""
    out = np.zeros(n)
    a = np.nan_to_num(np.asarray(a, dtype=float), nan=0.0)
    out[: len(a)] = a
    return out


def phi_l2(phi, phi_ref, dz):
    """Relative L2 distance over z of two volume-fraction profiles."""
    n = max(len(phi), len(phi_ref))
    a, b = padded(phi, n), padded(phi_ref, n)
    den = math.sqrt(np.sum(b * b) * dz)
    return math.sqrt(np.sum((a - b) ** 2) * dz) / den if den > 0 else float("nan")


def vx_l2(vx, vx_ref, phi_ref, dz):
    """Relative L2 distance over z of two velocity profiles, weighted by the reference's
    volume fraction: a bin a grain crossed once has a velocity but no weight in the flow,
    and unweighted it would dominate the norm of a dilute flow."""
    n = max(len(vx), len(vx_ref))
    w = padded(phi_ref, n)
    a = np.asarray(list(vx) + [np.nan] * (n - len(vx)), dtype=float)
    b = np.asarray(list(vx_ref) + [np.nan] * (n - len(vx_ref)), dtype=float)
    ok = np.isfinite(a) & np.isfinite(b) & (w > 0)
    if not ok.any():
        return float("nan")
    num = np.sum(w[ok] * (a[ok] - b[ok]) ** 2) * dz
    den = np.sum(w[ok] * b[ok] ** 2) * dz
    return math.sqrt(num / den) if den > 0 else float("nan")


def pairwise_rms(values, distance):
    """rms over all pairs of members of distance(a, b): the size of the difference two runs
    that differ only by chaos have. NaN with fewer than two members."""
    d = [distance(values[i], values[j])
         for i in range(len(values)) for j in range(i + 1, len(values))]
    d = [x for x in d if math.isfinite(x)]
    return math.sqrt(sum(x * x for x in d) / len(d)) if d else float("nan")


def classify(error, noise, factor=NOISE_FACTOR):
    """'error' if the difference is beyond factor noise levels, 'noise' if within, '?' if
    either is unknown."""
    if not (math.isfinite(error) and math.isfinite(noise)):
        return "?"
    return "error" if abs(error) > factor * noise else "noise"


def systematic(error, noise):
    """The part of an error the noise does not explain, sqrt(e^2 - n^2) (0 within the noise):
    for independent contributions the squares add."""
    if not (math.isfinite(error) and math.isfinite(noise)):
        return float("nan")
    return math.sqrt(max(0.0, error * error - noise * noise))


def score(errors, noises, factor=NOISE_FACTOR):
    """One number per setting: its worst metric in units of that metric's threshold
    (factor noise levels), floored at 1, so that every setting within the noise on all
    metrics scores 1 and they are ranked by cost alone."""
    s = 1.0
    for e, n in zip(errors, noises):
        if math.isfinite(e) and math.isfinite(n) and n > 0:
            s = max(s, abs(e) / (factor * n))
    return s


def pareto_front(costs, errors):
    """Indices of the settings no other setting dominates (cost <= and error <=, one of them
    strictly); NaN errors are never optimal. Ties in both keep every tied setting."""
    idx = []
    for i, (ci, ei) in enumerate(zip(costs, errors)):
        if not (math.isfinite(ci) and math.isfinite(ei)):
            continue
        dominated = False
        for j, (cj, ej) in enumerate(zip(costs, errors)):
            if j == i or not (math.isfinite(cj) and math.isfinite(ej)):
                continue
            if cj <= ci and ej <= ei and (cj < ci or ej < ei):
                dominated = True
                break
        if not dominated:
            idx.append(i)
    return idx


def largest_accurate(dts, scores):
    """The largest dt whose score is 1 (every metric within the noise) with every smaller dt
    also at 1: a dt that passes only by luck above a failing one is not recommended."""
    best = None
    for dt, s in sorted(zip(dts, scores)):
        if not math.isfinite(s) or s > 1.0:
            break
        best = dt
    return best


def captured_fraction(tau, t1, t2):
    """Mean of 1 - exp(-t/tau) over [t1, t2]: the part of a change of V_L that a run started
    from another setting's stationary state shows in that window, if V relaxes to its new
    limit exponentially with the time constant tau of the transient."""
    if not (math.isfinite(tau) and tau > 0 and t2 > t1):
        return float("nan")
    return 1.0 - tau * (math.exp(-t1 / tau) - math.exp(-t2 / tau)) / (t2 - t1)
