"""Estimation over a whole record with the EKF (the batch API)."""

from __future__ import annotations

import math

import numpy as np

from platvib.apps.estimation.data import check_data, excitation_problem
from platvib.apps.estimation.filter import _GAP, force_pieces, reopen_parameters, reset_motion
from platvib.apps.estimation.observer import ObserverSettings, StiffnessObserver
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
    s = StiffnessObserver(settings, **overrides).settings
    n = t.size
    fit, size = _warmup(t, f, y, s, file)
    obs = StiffnessObserver.from_warmup(fit, t[:size], f[:size], y[:size], s)
    with np.errstate(over="ignore", invalid="ignore"):  # a divergence is reported below
        thetas, covs, nis, gaps, innov = _run(obs, t, f, y)
    values, std = derived(thetas, covs)
    jw = size - 1 - obs.lookahead  # the end of the warm-up window, as the observer sees it
    obs.check_warmup({k: v[jw] for k, v in values.items()}, {k: v[jw] for k, v in std.items()})
    problem = _run_problem(t, thetas, nis, s)
    final_values = {k: float(v[-1]) for k, v in values.items()}
    rho, widen = innovation_correlation(innov)
    final_std = {k: float(v[-1]) * widen for k, v in std.items()}
    problem = problem or excitation_problem(t, f, y)
    problem = problem or obs.final_problem(final_values, final_std, float(np.median(np.diff(t))))
    w = min(s.nis_window, n - 1 - obs.lookahead)
    final = Estimate(
        time=float(t[n - 1 - obs.lookahead] - t[0]),
        **final_values,
        std=final_std,
        samples=n,
        nis=float(np.mean(nis[np.isfinite(nis)][-w:])),
        problem=problem,
        warnings=tuple(obs.warnings),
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
        position_noise=obs.position_noise,
        warmup_samples=size,
        final=final,
        hold=s.hold,
        gaps=gaps,
        innovation_correlation=rho,
        std_widening=widen,
    )


def _warmup(t, f, y, s: ObserverSettings, file):
    """The warm-up fit on growing prefixes of the record; ``(fit, samples)``."""
    n = t.size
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
    return fit, size


def _run_problem(t, thetas, nis, s: ObserverSettings) -> str | None:
    """Divergence of a whole run: a non-finite state, or a high mean NIS at the end."""
    if not np.all(np.isfinite(thetas)):
        bad = int(np.argmax(~np.all(np.isfinite(thetas), axis=1)))
        return f"divergence: non-finite state at t = {t[bad] - t[0]:.6g} s"
    nis = nis[np.isfinite(nis)]
    w = min(s.nis_window, nis.size)
    last = float(np.mean(nis[-w:]))
    if last > s.nis_limit:
        return (
            f"divergence: mean NIS {last:.3g} over the last {w} samples (about 1 when consistent)"
        )
    return None


def _run(obs: StiffnessObserver, t, f, y):
    """The EKF of a started observer over a whole record (vectorised inputs, plain loop)."""
    sc = obs.scales
    ekf = obs.filter
    n = t.size
    thetas = np.full((n, 3), np.nan)
    covs = np.full((n, 3, 3), np.nan)
    nis = np.full(n, np.nan)
    innov = np.full(n, np.nan)
    tau = (t - t[0]) * sc.omega
    fa, fb, e2, e3 = force_pieces(t, f / sc.force, obs.settings.hold)
    yt = y / sc.y
    dt = np.diff(t)
    gap = np.zeros(n, dtype=bool)
    gap[1:] = dt > _GAP * float(np.median(dt[: obs.warmup_samples - 1]))
    d = sc.theta()
    dd = np.outer(d, d)
    j0 = obs.start
    thetas[: j0 + 1] = np.asarray(ekf.x).reshape(5)[2:]
    covs[: j0 + 1] = np.asarray(ekf.P)[2:, 2:]
    step = ekf.step
    update = obs.detector.update
    reopen = obs.settings.change_uncertainty
    stop = n - obs.lookahead  # the last intervals wait for samples that never come
    for i in range(j0 + 1, stop):
        if gap[i]:
            ekf.P = reset_motion(ekf.P)
        nu, S = step(fa[i], fb[i], tau[i] - tau[i - 1], dt[i - 1], yt[i], e2[i], e3[i])
        nis[i] = nu * nu / S
        if update(nis[i]):
            ekf.P = reopen_parameters(ekf.P, ekf.x, reopen)
        innov[i] = nu / math.sqrt(S) if S > 0 else math.nan
        thetas[i] = ekf.x.reshape(5)[2:]
        covs[i] = np.asarray(ekf.P)[2:, 2:]
    thetas[stop:] = thetas[stop - 1]  # the estimate at t_i is that of t_(i - lookahead)
    covs[stop:] = covs[stop - 1]
    thetas *= d
    covs *= dd
    return thetas, covs, nis, int(gap.sum()), innov


def innovation_correlation(innov) -> tuple[float, float]:
    """Whiteness of the normalised innovations over the last quarter of a run (what the
    final estimate rests on; a change of the parameters earlier is not held against it).

    Batch means: for blocks of 10, 50 and 200 samples, ``R = L var(block means)`` is 1 for
    white innovations (the filter's model fits the record) and grows with their long-range
    correlation (a model error: the wrong intersample model, a system that is not 1-DOF),
    which makes a covariance built on white innovations too small by about ``R``.

    Args:
        innov: Normalised innovations ``nu / sqrt(S)`` of every sample (NaN where none).

    Returns:
        ``(R, widening)``: the largest ratio, and ``sqrt(R)`` where it is significant
        (above ``1 + 3 sqrt(2 / (blocks - 1))``), else 1.
    """
    e = np.asarray(innov, dtype=float)
    e = e[(3 * e.size) // 4 :]
    e = e[np.isfinite(e)]
    worst, widen = 1.0, 1.0
    for L in (10, 50, 200):
        nb = e.size // L
        if nb < 10:
            continue
        means = e[: nb * L].reshape(nb, L).mean(axis=1)
        R = float(L * np.var(means, ddof=1))
        worst = max(worst, R)
        if R > 1.0 + 3.0 * math.sqrt(2.0 / (nb - 1)):
            widen = max(widen, math.sqrt(R))
    return worst, widen


__all__ = ["estimate", "innovation_correlation"]
