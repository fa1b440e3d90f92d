"""Does a whole-record fit's residual still hold the response? (a model that is too small).

The output-error residual of a correct 1-DOF fit is noise: uncorrelated with the model's
own response at every frequency. A record that is not 1-DOF (a second mass hanging on the
measured one) or not linear (a stiffening spring) leaves a residual that follows the
response over some band: around the second mode, or around the resonance where the spring
works hardest. Over consecutive bands of :data:`BAND_BINS` excited bins the residual is
regressed on the model's response, weighted by each bin's own noise variance; each band's
normalised gain ``z_b`` is complex standard normal under a correct model, so
``sum |z_b|^2`` is chi-square with ``2 n_bands`` dof.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["BAND_BINS", "RELATIVE_FLOOR", "chi2_quantile", "structure_test"]

#: Excited bins per band of the test.
BAND_BINS = 64
#: Smallest noise the test assumes, relative to the response at each bin: a model error
#: below it changes no estimate (a noise-free record would otherwise fail on round-off).
RELATIVE_FLOOR = 1e-3


def chi2_quantile(dof: float, z: float) -> float:
    """The chi-square quantile at the probability of the normal quantile ``z`` (scipy's).

    Args:
        dof: Degrees of freedom.
        z: Normal quantile of the probability (3.09: 99.9 %).
    """
    from scipy import stats

    return float(stats.chi2.ppf(stats.norm.cdf(z), dof))


def structure_test(omega, Y, weight, r, v) -> tuple[float, int, float]:
    """``(chi2, dof, worst_hz)``: the residual's regression on the response, and the band
    where it is strongest.

    Args:
        omega: Excited bins [rad/s].
        Y: Measured position coefficients at those bins.
        weight: Weight of each bin (the residual is ``(Y - model) * weight``).
        r: Residual, real then imaginary parts (2 n).
        v: Noise variance of each real row (2 n).
    """
    n = omega.size
    res = (r[:n] + 1j * r[n:]) / weight
    model = Y - res
    # of each real component; at least RELATIVE_FLOOR of the response (a noise-free record's
    # residual is round-off and truncation, correlated with the response but of no weight)
    var = np.maximum(v[:n] / weight**2, 0.5 * (RELATIVE_FLOOR * np.abs(model)) ** 2)
    order = np.argsort(omega, kind="stable")
    bands = max(order.size // BAND_BINS, 1)
    total, worst, worst_hz = 0.0, -1.0, float("nan")
    for idx in np.array_split(order, bands):
        a = np.sum(np.abs(model[idx]) ** 2 / var[idx])
        if not a > 0:
            continue
        z = np.sum(res[idx] * np.conj(model[idx]) / var[idx]) / math.sqrt(a)
        z2 = float(abs(z) ** 2)
        total += z2
        if z2 > worst:
            worst, worst_hz = z2, float(np.median(omega[idx]) / (2 * math.pi))
    return total, 2 * bands, worst_hz
