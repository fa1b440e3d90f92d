"""Least-squares warm-up: a first estimate of k, b, m from a window of samples."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.apps.estimation.data import excitation_problem
from platvib.errors import EstimationError


# ---------------------------------------------------------------------------- warm-up
@dataclass(frozen=True)
class WarmupFit:
    """Least-squares estimate from the doubly integrated equation of motion.

    Attributes:
        stiffness: k [N/m].
        damping: b [N s/m].
        mass: m [kg].
        velocity0: Velocity at the first sample [m/s].
        relative_se: Relative standard errors of (k, m) from the fit.
        samples: Samples used.
        robust_se: The same, widened by :func:`_residual_correlation` of the fit's residuals
            (which are far from white: integrated noise, or a model error), for comparing
            the fit with the filter.
    """

    stiffness: float
    damping: float
    mass: float
    velocity0: float
    relative_se: tuple[float, float]
    samples: int
    robust_se: tuple[float, float] = (float("nan"), float("nan"))


def _cumtrapz(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(v)
    out[1:] = np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))
    return out


def warmup_fit(t, f, y) -> WarmupFit:
    """A least-squares first estimate of k, b, m (no hand tuning, any k/m).

    Two fits, the more certain physical one wins: the doubly integrated equation
    (:func:`_integral_fit`, good while the sampling is fine against the dynamics) and, for
    uniform sampling, the exact discrete model of a linearly interpolated force
    (:func:`_arx_fit`, good up to a few samples per period, ill-conditioned at very
    fine sampling).

    Args:
        t: Time [s].
        f: Force [N].
        y: Position [m].

    Raises:
        EstimationError: neither fit is physical (k <= 0 or m <= 0) or both are singular.
    """
    t = np.asarray(t, dtype=float)
    fits, errors = [], []
    for fn in (_integral_fit, _arx_fit):
        try:
            fits.append(fn(t, f, y))
        except EstimationError as exc:
            errors.append(exc.message)
    if not fits:
        raise EstimationError(errors[0])
    return min(fits, key=lambda w: max(w.relative_se))


def _residual_correlation(resid) -> float:
    """Variance ratio by batch means of least-squares residuals: ``L var(block means) /
    var`` for blocks of 8, 32 and 128 samples (at least 10 blocks), the largest, at least 1.
    A least-squares covariance built on white residuals is too small by about this factor.

    Args:
        resid: Residuals in sample order.
    """
    e = np.asarray(resid, dtype=float)
    e = e - e.mean()
    var = float(e @ e) / max(e.size, 1)
    worst = 1.0
    for L in (8, 32, 128):
        nb = e.size // L
        if nb < 10 or var <= 0:
            continue
        means = e[: nb * L].reshape(nb, L).mean(axis=1)
        worst = max(worst, L * float(np.mean(means**2)) / var)
    return worst


def _scaled_lstsq(A, target):
    """Least squares on unit-norm columns; ``(A_scaled, scale, coef_scaled, residual)``."""
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    As = A / scale
    coef, _, rank, _ = np.linalg.lstsq(As, target, rcond=None)
    if rank < A.shape[1]:
        raise EstimationError("least-squares warm-up is singular: insufficient excitation")
    return As, scale, coef, target - As @ coef


def _arx_fit(t, f, y) -> WarmupFit:
    """``y_n = a1 y_n-1 + a2 y_n-2 + b0 f_n + b1 f_n-1 + b2 f_n-2`` (exact for a FOH force)."""
    dt = np.diff(t)
    h = float(np.mean(dt))
    if np.ptp(dt) > 1e-6 * h:
        raise EstimationError("discrete-time warm-up needs uniform sampling")
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    A = np.column_stack([y[1:-1], y[:-2], f[2:], f[1:-1], f[:-2]])
    target = y[2:]
    As, scale, coef, resid = _scaled_lstsq(A, target)
    s2 = float(resid @ resid) / max(target.size - 5, 1)
    cov = np.linalg.pinv(As.T @ As) * s2 / np.outer(scale, scale)
    coef = coef / scale

    def convert(p):
        a1, a2 = p[0], p[1]
        disc = a1 * a1 + 4 * a2
        if disc < 0:
            r = math.sqrt(-a2)
            phi = math.atan2(math.sqrt(-disc), a1)
            c = 2 * math.log(r) / h
            a = -(math.log(r) ** 2 + phi**2) / h**2
        else:
            z1, z2 = (a1 + math.sqrt(disc)) / 2, (a1 - math.sqrt(disc)) / 2
            if z1 <= 0 or z2 <= 0:
                raise EstimationError("discrete-time warm-up has a non-physical pole")
            l1, l2 = math.log(z1) / h, math.log(z2) / h
            c, a = l1 + l2, -l1 * l2
        gain = (p[2] + p[3] + p[4]) / (1 - a1 - a2)
        return np.array([1.0 / gain, -c / (-a * gain), 1.0 / (-a * gain)])  # k, b, m

    kbm = convert(coef)
    k, b, m = kbm
    if not (k > 0 and m > 0) or not np.all(np.isfinite(kbm)):
        raise EstimationError(
            f"least-squares warm-up gives non-physical k = {k:.4g} N/m, m = {m:.4g} kg"
        )
    J = np.zeros((3, 5))
    for j in range(5):
        e = 1e-7 * max(abs(coef[j]), 1e-12)
        p = coef.copy()
        p[j] += e
        try:
            J[:, j] = (convert(p) - kbm) / e
        except (EstimationError, ValueError, ZeroDivisionError):
            J[:, j] = np.inf
    var = np.einsum("ij,jk,ik->i", J, cov, J)
    se = np.sqrt(np.maximum(var, 0.0))
    widen = math.sqrt(_residual_correlation(resid))
    return WarmupFit(
        stiffness=float(k),
        damping=float(b),
        mass=float(m),
        velocity0=float((y[1] - y[0]) / h),
        relative_se=(float(se[0] / k), float(se[2] / m)),
        samples=int(t.size),
        robust_se=(float(widen * se[0] / k), float(widen * se[2] / m)),
    )


def _integral_fit(t, f, y) -> WarmupFit:
    """Fit ``m y + b I[y] + k II[y] + c0 + c1 t = II[f]`` by least squares.

    ``I`` and ``II`` are single and double time integrals from the first sample, so no noisy
    derivative is formed; the constants carry the initial position and velocity.
    """
    t = np.asarray(t, dtype=float) - float(t[0])
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    i1 = _cumtrapz(y, t)
    i2 = _cumtrapz(i1, t)
    target = _cumtrapz(_cumtrapz(f, t), t)
    A = np.column_stack([y, i1, i2, np.ones_like(t), t])
    As, scale, coef, resid = _scaled_lstsq(A, target)
    dof = max(t.size - 5, 1)
    s2 = float(resid @ resid) / dof
    cov = np.linalg.pinv(As.T @ As) * s2
    coef = coef / scale
    se = np.sqrt(np.maximum(np.diag(cov), 0.0)) / scale
    m, b, k = coef[0], coef[1], coef[2]
    if not (m > 0 and k > 0) or not math.isfinite(m * k):
        raise EstimationError(
            f"least-squares warm-up gives non-physical k = {k:.4g} N/m, m = {m:.4g} kg"
        )
    y0 = float(y[0])
    v0 = -(coef[4] + b * y0) / m
    widen = math.sqrt(_residual_correlation(resid))
    quad = _quadrature_error(t, f, y, np.array([k, m]))
    rk = math.hypot(widen * se[2] / k, quad[0] / k)
    rm = math.hypot(widen * se[0] / m, quad[1] / m)
    return WarmupFit(
        stiffness=float(k),
        damping=float(b),
        mass=float(m),
        velocity0=float(v0),
        relative_se=(float(se[2] / k), float(se[0] / m)),
        samples=int(t.size),
        robust_se=(float(rk), float(rm)),
    )


def _quadrature_error(t, f, y, km) -> np.ndarray:
    """``|k, m|`` of the same fit with Simpson's cumulative integrals minus the trapezoidal
    fit's: the size of the fit's own discretisation error (0 where Simpson's rule cannot
    run)."""
    from scipy.integrate import cumulative_simpson

    def cum(v):
        return cumulative_simpson(v, x=t, initial=0.0)

    try:
        i1 = cum(y)
        A = np.column_stack([y, i1, cum(i1), np.ones_like(t), t])
        _, scale, coef, _ = _scaled_lstsq(A, cum(cum(f)))
    except (EstimationError, ValueError, np.linalg.LinAlgError):
        return np.zeros(2)
    coef = coef / scale
    return np.abs(np.array([coef[2], coef[0]]) - km)


_MATCH_MAX = 1024  # samples used by the noise matching


def _try_window(t, f, y) -> tuple[WarmupFit | None, str]:
    """The warm-up fit of one window, or None and why not."""
    problem = excitation_problem(t, f, y)
    if problem:
        return None, f"{problem} (first {t.size} samples)"
    try:
        fit = warmup_fit(t, f, y)
    except EstimationError as exc:
        return None, f"{exc.message} (first {t.size} samples)"
    if max(fit.relative_se) >= 0.1:
        return None, (
            f"warm-up fit too uncertain (relative s.e. of k {fit.relative_se[0]:.2g}, of m "
            f"{fit.relative_se[1]:.2g}; first {t.size} samples)"
        )
    return fit, "ok"


__all__ = ["WarmupFit", "warmup_fit"]
