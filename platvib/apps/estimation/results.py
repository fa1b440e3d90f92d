"""Estimates and their uncertainty: k, b, m, f_n, zeta from the parameter states."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Names of the reported quantities, in order.
QUANTITIES = ("stiffness", "damping", "mass", "natural_frequency_hz", "damping_ratio")


# ---------------------------------------------------------------------------- results
def derived(theta: np.ndarray, cov: np.ndarray) -> tuple[dict, dict]:
    """k, b, m, f_n, zeta and their standard deviations from ``(-k/m, -b/m, 1/m)``.

    Args:
        theta: Parameter states ``(a, c, g) = (-k/m, -b/m, 1/m)``, shape (..., 3) [SI].
        cov: Their covariance, shape (..., 3, 3).

    Returns:
        ``(values, std)``: dicts over :data:`QUANTITIES` (delta method for the std).
    """
    theta = np.asarray(theta, dtype=float)
    cov = np.asarray(cov, dtype=float)
    a, c, g = theta[..., 0], theta[..., 1], theta[..., 2]
    z = np.zeros_like(a)
    with np.errstate(invalid="ignore", divide="ignore"):
        sa = np.sqrt(-a)
        values = {
            "stiffness": -a / g,
            "damping": -c / g,
            "mass": 1.0 / g,
            "natural_frequency_hz": sa / (2 * math.pi),
            "damping_ratio": -c / (2 * sa),
        }
        jac = {
            "stiffness": (-1 / g, z, a / g**2),
            "damping": (z, -1 / g, c / g**2),
            "mass": (z, z, -1 / g**2),
            "natural_frequency_hz": (-1 / (4 * math.pi * sa), z, z),
            "damping_ratio": (-c / (4 * sa**3), -1 / (2 * sa), z),
        }
        std = {}
        for name, j in jac.items():
            J = np.stack(j, axis=-1)
            var = np.einsum("...i,...ij,...j->...", J, cov, J)
            std[name] = np.sqrt(np.maximum(var, 0.0))
    return values, std


def _derived_scalar(theta, cov) -> tuple[dict, dict]:
    """:func:`derived` for one sample in plain floats (the streaming path: ~10x faster)."""
    a, c, g = theta
    (p00, p01, p02), (_, p11, p12), (_, _, p22) = cov
    nan = float("nan")
    if g == 0.0 or a >= 0.0:
        return dict.fromkeys(QUANTITIES, nan), dict.fromkeys(QUANTITIES, nan)
    sa = math.sqrt(-a)
    ig = 1.0 / g
    ja, jg = -ig, a * ig * ig  # d k / d(a, g)
    jc, jgb = -ig, c * ig * ig  # d b / d(c, g)
    jm = -ig * ig
    jf = -1.0 / (4 * math.pi * sa)
    jza, jzc = -c / (4 * sa**3), -1.0 / (2 * sa)

    def root(v):
        return math.sqrt(v) if v > 0 else (0.0 if v == 0 else nan)

    values = {
        "stiffness": -a * ig,
        "damping": -c * ig,
        "mass": ig,
        "natural_frequency_hz": sa / (2 * math.pi),
        "damping_ratio": -c / (2 * sa),
    }
    std = {
        "stiffness": root(ja * ja * p00 + 2 * ja * jg * p02 + jg * jg * p22),
        "damping": root(jc * jc * p11 + 2 * jc * jgb * p12 + jgb * jgb * p22),
        "mass": root(jm * jm * p22),
        "natural_frequency_hz": root(jf * jf * p00),
        "damping_ratio": root(jza * jza * p00 + 2 * jza * jzc * p01 + jzc * jzc * p11),
    }
    return values, std


@dataclass(frozen=True)
class Estimate:
    """The observer's estimate at one sample.

    Attributes:
        time: Time of the sample [s] (from the first sample).
        stiffness: k [N/m].
        damping: b [N s/m].
        mass: m [kg].
        natural_frequency_hz: sqrt(k/m)/2pi [Hz].
        damping_ratio: b/(2 sqrt(k m)) [-].
        std: Standard deviation of each of the above, by name.
        samples: Samples used so far.
        nis: Mean normalised innovation squared over the last ``nis_window`` samples.
        problem: Why the numbers cannot be trusted, or None.
        warnings: What a user must know besides (the warm-up fit disagreeing with the
            filter, changes detected).
    """

    time: float
    stiffness: float
    damping: float
    mass: float
    natural_frequency_hz: float
    damping_ratio: float
    std: dict
    samples: int
    nis: float
    problem: str | None = None
    warnings: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """True when no problem was detected."""
        return self.problem is None

    def to_dict(self) -> dict:
        """The design's JSON document of ``platvib estimate --json`` (plus ``nis``)."""
        doc = {name: float(getattr(self, name)) for name in QUANTITIES}
        doc["std"] = {name: float(self.std[name]) for name in QUANTITIES}
        doc["samples"] = int(self.samples)
        doc["nis"] = float(self.nis)
        return doc


@dataclass(frozen=True, eq=False)
class EstimationResult:
    """A whole estimation run: the history at every sample and the final estimate.

    Attributes:
        time: Sample times [s] from the first sample.
        values: Estimates over time by name (:data:`QUANTITIES`), arrays.
        std: Their standard deviations, arrays.
        parameters: Parameter states ``(-k/m, -b/m, 1/m)`` over time, N x 3 [SI].
        covariance: Their covariance, N x 3 x 3.
        nis: Normalised innovation squared of every sample (NaN for the first).
        position_noise: Position noise std the filter used [m].
        warmup_samples: Samples of the least-squares warm-up.
        final: The final :class:`Estimate`.
        hold: Intersample model of the force the filter used.
        gaps: Gaps in the record (steps over 3 times the typical one) at which the motion
            states were re-initialised.
        innovation_correlation: Largest batch-means variance ratio of the normalised
            innovations over the last quarter (about 1 when the filter's model fits the
            record; :func:`platvib.apps.estimation.batch.innovation_correlation`).
        std_widening: Factor applied to the final estimate's std for that correlation
            (``sqrt(ratio)`` when significant, else 1).
    """

    time: np.ndarray
    values: dict
    std: dict
    parameters: np.ndarray
    covariance: np.ndarray
    nis: np.ndarray
    position_noise: float
    warmup_samples: int
    final: Estimate
    hold: str = "band-limited"
    gaps: int = 0
    innovation_correlation: float = 1.0
    std_widening: float = 1.0

    def to_dict(self) -> dict:
        """The final estimate as the design's JSON document."""
        return self.final.to_dict()

    def nees(self, mass: float, damping: float, stiffness: float, index: int = -1) -> float:
        """NEES of the parameter states against the truth (chi-square with 3 dof if consistent).

        Args:
            mass: True m [kg].
            damping: True b [N s/m].
            stiffness: True k [N/m].
            index: The sample.
        """
        truth = np.array([-stiffness / mass, -damping / mass, 1.0 / mass])
        e = self.parameters[index] - truth
        return float(e @ np.linalg.solve(self.covariance[index], e))


__all__ = ["QUANTITIES", "Estimate", "EstimationResult", "derived"]
