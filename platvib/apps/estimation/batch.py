"""Estimation over a whole record with the EKF (the batch API)."""

from __future__ import annotations

import math

import numpy as np

from platvib.apps.estimation.data import check_data, excitation_problem
from platvib.apps.estimation.observer import ObserverSettings, StiffnessObserver, _Scales
from platvib.apps.estimation.results import Estimate, EstimationResult, derived
from platvib.apps.estimation.warmup import _try_window
from platvib.errors import EstimationError


# ---------------------------------------------------------------------------- batch API
def estimate(
    t,
    f,
    y,
    settings: ObserverSettings | None = None,
    *,
    file: str | None = None,
    names=("t", "f", "y"),
    check: bool = True,
    **overrides,
) -> EstimationResult:
    """Estimate k, b, m from a whole record of force and position.

    Args:
        t: Sample times [s] (strictly increasing, need not be uniform).
        f: Force [N].
        y: Position [m].
        settings: Observer tuning (defaults need none).
        file: Data file name, for messages.
        names: Column names, for messages.
        check: Raise on a detected problem (False: return it in ``final.problem``).
        **overrides: Fields of :class:`ObserverSettings`.

    Returns:
        The history and the final estimate.

    Raises:
        DataError: unusable data.
        EstimationError: insufficient excitation or divergence (if ``check``; always when
            the warm-up finds no trustworthy first estimate, as there is nothing to return).
    """
    t, f, y = check_data(t, f, y, file=file, names=names)
    problem = excitation_problem(t, f, y)
    if problem and check:
        raise EstimationError(problem, file=file)
    obs = StiffnessObserver(settings, **overrides)
    s = obs.settings
    n = t.size
    thetas = np.full((n, 3), np.nan)
    covs = np.full((n, 3, 3), np.nan)
    nis = np.full(n, np.nan)
    # warm-up on growing prefixes
    size = min(s.warmup, n)
    while True:
        fit, why = _try_window(t[:size], f[:size], y[:size])
        if fit is not None or size >= min(n, s.warmup_max):
            break
        size = min(2 * size, n, s.warmup_max)
    if fit is None:
        if not why.startswith(("insufficient", "no excitation", "position")):
            why = f"insufficient excitation: {why}"
        raise EstimationError(why, file=file)
    omega = math.sqrt(fit.stiffness / fit.mass)
    ys = float(np.sqrt(np.mean(y[:size] ** 2)))
    obs._scales = _Scales(omega=omega, y=ys, force=fit.stiffness * ys)
    sc = obs._scales
    if s.position_noise is not None:
        r = (s.position_noise / sc.y) ** 2
    else:
        r = obs._match_noise(fit, t[:size], f[:size], y[:size])
    ekf = obs._make_ekf(fit, t, f, y, r)
    tau = (t - t[0]) * sc.omega
    ft = f / sc.force
    yt = y / sc.y
    d = sc.theta()
    dd = np.outer(d, d)
    thetas[0] = ekf.x.reshape(5)[2:] * d
    covs[0] = np.asarray(ekf.P)[2:, 2:] * dd
    step = ekf.step
    for i in range(1, n):
        nu, S = step(ft[i - 1], ft[i], tau[i] - tau[i - 1], t[i] - t[i - 1], yt[i])
        nis[i] = nu * nu / S
        x = ekf.x
        thetas[i] = x.reshape(5)[2:]
        covs[i] = np.asarray(ekf.P)[2:, 2:]
    thetas[1:] *= d
    covs[1:] *= dd
    values, std = derived(thetas, covs)
    problem = None
    if not np.all(np.isfinite(thetas)):
        bad = int(np.argmax(~np.all(np.isfinite(thetas), axis=1)))
        problem = f"divergence: non-finite state at t = {t[bad] - t[0]:.6g} s"
    else:
        w = min(s.nis_window, n - 1)
        last = float(np.mean(nis[-w:]))
        if last > s.nis_limit:
            problem = (
                f"divergence: mean NIS {last:.3g} over the last {w} samples (about 1 when "
                "consistent)"
            )
    final_values = {k: float(v[-1]) for k, v in values.items()}
    final_std = {k: float(v[-1]) for k, v in std.items()}
    problem = problem or excitation_problem(t, f, y)
    obs._ekf = ekf
    obs._dt = float(np.median(np.diff(t)))
    problem = problem or obs._state_problem(final_values, final_std, final=True)
    w = min(s.nis_window, n - 1)
    final = Estimate(
        time=float(t[-1] - t[0]),
        **final_values,
        std=final_std,
        samples=n,
        nis=float(np.mean(nis[-w:])),
        problem=problem,
    )
    if problem and check:
        raise EstimationError(problem, file=file)
    return EstimationResult(
        time=t - t[0],
        values=values,
        std=std,
        parameters=thetas,
        covariance=covs,
        nis=nis,
        position_noise=math.sqrt(r) * sc.y,
        warmup_samples=size,
        final=final,
    )


__all__ = ["estimate"]
