"""The semi-active (clipped skyhook) damper over the workspace by statistical linearisation.

The clipped skyhook force at a mount, ``F = -g(v_a, v_r) / m`` with
``g = clip(c_sky v_a / v_r, c_min, c_max) v_r`` when ``v_a v_r > 0`` and ``c_min v_r``
otherwise (:class:`~platvib.apps.control.designs.ClippedSkyhook`), is replaced by the linear
law ``g ~ k_a v_a + k_r v_r`` that minimises the mean-square error for the Gaussian
velocities of the closed loop it forms (statistical linearisation): ``(k_a, k_r) =
Sigma^-1 E[(v_a, v_r) g]``, with ``Sigma`` the covariance of ``(v_a, v_r)`` of the loop with
that law, by fixed-point iteration (one Lyapunov equation per step). ``g`` is continuous
and positively homogeneous of degree one, so for zero-mean Gaussian velocities
``(v_a, v_r) = L rho e(theta)`` (``L L^T = Sigma``, ``rho^2`` chi-square with 2 degrees of
freedom, ``theta`` uniform) the expectations are one-dimensional:
``E[v g] = 2 mean_theta(L e g(L e))`` and ``E[g^2] = 2 mean_theta(g(L e)^2)``, taken by the
trapezoidal rule on the periodic integrand.

The figures are those of the equivalent linear loop, except the RMS force: the linear law's
force scaled by ``sqrt(E[g^2] / E[(k . v)^2])``, as if the residual ``g - k . v`` (uncorrelated
with the velocities, with kinks: broadband) passed the actuator's lag like the linear command;
the lag filters it more, so this is an upper estimate (the unscaled figure, which drops the
residual, is the lower one: ``force_rms_lower_n``). Checked against time-domain simulations of
the clipped law on the built-in model (``scripts/bench_control.py``): tool RMS within 1.5 %,
the force's upper estimate 8-10 % high, its lower one 5 % low.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.apps.control.designs import ClippedSkyhook
from platvib.apps.control.evaluate import Figures, figures, shaped_loop
from platvib.apps.control.loop import Controller, h2_covariance
from platvib.apps.control.plant import ShapedPlant
from platvib.errors import ArgumentError

__all__ = ["EquivalentDamper", "damper_moments", "equivalent_damper"]

#: Points of the trapezoidal rule over the angle (error ~1e-7 at the clipping kinks).
ANGLES = 2048


def _g(law: ClippedSkyhook, a: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The total damper force magnitude law ``g(v_a, v_r)`` [N] (``F = -g / m`` per mount)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        wanted = np.where(r != 0, law.c_sky * a / r, 0.0)
    c = np.where(a * r > 0, np.clip(wanted, law.c_min, law.c_max), law.c_min)
    return c * r


def damper_moments(law: ClippedSkyhook, cov: np.ndarray, angles: int = ANGLES):
    """``(E[(v_a, v_r) g], E[g^2])`` for zero-mean Gaussian velocities of covariance ``cov``.

    Args:
        law: The clipped skyhook.
        cov: ``2 x 2`` covariance of ``(v_a, v_r)`` [m^2/s^2].
        angles: Points of the angular rule.
    """
    cov = 0.5 * (cov + cov.T)
    lo = np.linalg.cholesky(cov + 1e-30 * np.trace(cov) * np.eye(2))
    theta = 2.0 * np.pi * np.arange(angles) / angles
    e = lo @ np.vstack([np.cos(theta), np.sin(theta)])
    g = _g(law, e[0], e[1])
    return 2.0 * (e * g).mean(axis=1), 2.0 * float(np.mean(g * g))


def _law(gains: np.ndarray, m: int, c_sky: float) -> Controller:
    """``u_j = -(k_a v_a,j + k_r v_r,j) / m`` on the ideal velocity signals."""
    names = tuple(f"platform_vel:{j}" for j in range(m)) + tuple(f"rel_vel:{j}" for j in range(m))
    d = np.zeros((m, 2 * m))
    for j in range(m):
        d[j, j] = -gains[j, 0] / m
        d[j, m + j] = -gains[j, 1] / m
    empty = (np.zeros((0, 0)), np.zeros((0, 2 * m)), np.zeros((m, 0)))
    info = {"skyhook_damping": float(c_sky), "equivalent_gains": gains.tolist()}
    return Controller("semi-active", names, np.zeros(2 * m), *empty, d, info=info)


@dataclass(frozen=True, eq=False)
class EquivalentDamper:
    """The statistically linearised clipped skyhook at one configuration.

    Attributes:
        controller: The equivalent linear law.
        gains: ``(k_a, k_r)`` per mount [N s/m] (total over the mounts).
        figures: RMS figures (the force: the damper's own RMS, see the module docstring).
        iterations: Fixed-point iterations.
        converged: True when the gains settled to 1e-6.
        force_rms_lower_n: The lower estimate of the RMS force [N] (module docstring).
    """

    controller: Controller
    gains: np.ndarray
    figures: Figures
    iterations: int
    converged: bool
    force_rms_lower_n: float


def equivalent_damper(
    shaped: ShapedPlant, law: ClippedSkyhook, start: np.ndarray | None = None, max_iter: int = 60
) -> EquivalentDamper:
    """The clipped skyhook's statistical linearisation on the floor (module docstring).

    Args:
        shaped: The plant on the floor.
        law: The clipped skyhook.
        start: Starting gains ``(m, 2)`` (default ``(c_sky / 2, c_min)`` per mount).
        max_iter: Most fixed-point iterations.

    Raises:
        ArgumentError: the equivalent loop is unstable.
    """
    core = shaped.core
    m = core.m
    gains = np.tile([0.5 * law.c_sky, law.c_min], (m, 1)) if start is None else np.array(start)
    names = [f"platform_vel:{j}" for j in range(m)] + [f"rel_vel:{j}" for j in range(m)]
    converged = False
    for it in range(1, max_iter + 1):
        loop = shaped_loop(shaped, _law(gains, m, law.c_sky))
        cov = h2_covariance(loop, names, shaped.velocity_psd)
        new = np.empty_like(gains)
        for j in range(m):
            sub = cov[np.ix_([j, m + j], [j, m + j])]
            cross, _ = damper_moments(law, sub)
            new[j] = np.linalg.solve(sub, cross)
        step = np.max(np.abs(new - gains)) / max(np.max(np.abs(new)), 1e-300)
        gains = 0.5 * (gains + new) if it > 20 else new  # damped late: no 2-cycles
        if step < 1e-6:
            converged = True
            break
    ctrl = _law(gains, m, law.c_sky)
    ok, fig = figures(shaped, ctrl)
    if not ok:
        raise ArgumentError("the equivalent semi-active loop is unstable", field="controller")
    loop = shaped_loop(shaped, ctrl)
    cov = h2_covariance(loop, names, shaped.velocity_psd)
    ratios = []
    for j in range(m):
        sub = cov[np.ix_([j, m + j], [j, m + j])]
        _, g2 = damper_moments(law, sub)
        lin2 = gains[j] @ sub @ gains[j]
        ratios.append(math.sqrt(g2 / lin2) if lin2 > 0 else 1.0)
    lower = fig.force_rms_n
    fig = Figures(fig.tool_rms_m, fig.tool_acc_rms_m_s2, lower * max(ratios), fig.stroke_rms_m)
    return EquivalentDamper(ctrl, gains, fig, it, converged, lower)
