"""A platform move at many poses at once: the residuals of a named shaper and ``auto``'s
choice, with the work of the poses shared (the path of ``sweep --move``).

:func:`residuals_at_poses` and :func:`auto_at_poses` report what
:func:`~platvib.apps.move.plan.plan_move` reports pose by pose (the residuals and the move
time; no settle times, no shaped profile), from one stacked eigen-decomposition and one
certified peak search over every pose's decays
(:func:`~platvib.apps.move.response.decay_peaks`). ``auto`` makes the same choice as
``plan_move``'s: the same candidates in the same order (``plan._auto_steps``).
"""

from __future__ import annotations

import numpy as np

from platvib.analysis.platform_input import axis_index, platform_input_matrix
from platvib.analysis.statespace import check_stable
from platvib.apps.move.plan import (
    RATIO_LIMIT,
    _auto_steps,
    _check_options,
    _figures,
    _lowest_worst,
    _variants,
    shaped_modes,
)
from platvib.apps.move.profiles import Profile, rest_to_rest
from platvib.apps.move.response import (
    ModalSystem,
    decay_peaks,
    end_states,
    modal_systems,
    pair_index,
)
from platvib.apps.move.shapers import DESIGNERS, Shaper, design
from platvib.errors import ArgumentError

__all__ = ["auto_at_poses", "residuals_at_poses"]


def residuals_at_poses(
    lins,
    axis: str = "x",
    *,
    distance: float,
    vmax: float,
    amax: float,
    jerk: float | None = None,
    shaper: str = "ei",
    robustness: float = 0.2,
) -> dict:
    """The unshaped and the shaped move's residual at many poses at once.

    What :func:`~platvib.apps.move.plan.plan_move` reports as ``unshaped_residual``,
    ``residual`` and the move time for a named shaper (``auto``: :func:`auto_at_poses`),
    with one stacked eigen-decomposition, the end states of every pose at once and one certified
    peak search over all the decays (:func:`~platvib.apps.move.response.decay_peaks`); the
    shapers are designed per pose (closed forms).

    Args:
        lins: Linear models, one per pose.
        axis: ``x``, ``y`` or ``yaw``.
        distance: Distance [m or rad].
        vmax: Speed limit [m/s].
        amax: Acceleration limit [m/s^2].
        jerk: Jerk limit [m/s^3], or None.
        shaper: ``none`` or a designer name.
        robustness: Relative frequency error R the shaper must tolerate.

    Returns:
        ``{"unshaped_residual": (N, 3), "residual": (N, 3), "move_time_s": (N,),
        "shapers": [Shaper | None, ...]}`` [m, s].
    """
    if shaper not in ("none", *DESIGNERS):
        valid = ", ".join(("none", *DESIGNERS))
        raise ArgumentError(f"unknown shaper {shaper!r} (valid: {valid})", field="shaper")
    unshaped = rest_to_rest(distance, vmax, amax, jerk)
    lam, beta, g, end = _stacked_move(lins, axis, unshaped)
    shapers: list[Shaper | None] = []
    for i in range(len(lins)):
        chosen = None
        if shaper != "none":
            modes = shaped_modes(ModalSystem(lam[i], beta[i], g[i]), unshaped, end_state=end[i])
            if modes:
                chosen = design(shaper, modes, robustness=robustness)
        shapers.append(chosen)
    return _stacked_residuals(lam, g, end, unshaped, shapers)


def _stacked_move(lins, axis: str, unshaped: Profile):
    """The modal systems of many poses in one stacked decomposition and their states at the
    end of the unshaped move: ``(lam, beta, G, end)``."""
    col = axis_index(axis)
    lam, beta, g = modal_systems(
        np.stack([lin.M for lin in lins]),
        np.stack([lin.C for lin in lins]),
        np.stack([lin.K for lin in lins]),
        np.stack([platform_input_matrix(lin)[:, col] for lin in lins]),
        np.stack([lin.tool_jacobian for lin in lins]),
    )
    return lam, beta, g, end_states(lam, beta, unshaped)


def _stacked_residuals(lam, g, end, unshaped: Profile, shapers: list) -> dict:
    """The unshaped and shaped residuals of many poses in one certified peak search, and
    the move times (the dict of :func:`residuals_at_poses`)."""
    factor = np.ones_like(end)
    for i, chosen in enumerate(shapers):
        if chosen is not None:
            t = chosen.times_s
            factor[i] = np.exp(lam[i][:, None] * (t[-1] - t)) @ chosen.amplitudes
    coeff = g * end[:, None, :]
    lam_m, unshaped_c = _merged_stack(lam, coeff)
    _, shaped_c = _merged_stack(lam, coeff * factor[:, None, :])
    peaks = decay_peaks(np.concatenate([lam_m, lam_m]), np.concatenate([unshaped_c, shaped_c]))
    n = len(shapers)
    return {
        "unshaped_residual": peaks[:n],
        "residual": peaks[n:],
        "move_time_s": np.array(
            [unshaped.duration + (s.duration if s else 0.0) for s in shapers], dtype=float
        ),
        "shapers": shapers,
    }


def _merged_stack(lam: np.ndarray, coeff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Conjugate pairs merged row by row (:func:`merge_pairs`) when every row pairs fully
    (no real eigenvalue), else the decays as they are."""
    pos, neg = [], []
    for row in lam:
        pairs = pair_index(row)
        if pairs is None or pairs[2].size:
            return lam, coeff
        pos.append(pairs[0])
        neg.append(pairs[1])
    pos, neg = np.stack(pos), np.stack(neg)
    merged = np.take_along_axis(coeff, pos[:, None, :], axis=2) + np.conj(
        np.take_along_axis(coeff, neg[:, None, :], axis=2)
    )
    return np.take_along_axis(lam, pos, axis=1), merged


def _peaks_of_many(parts: list) -> list:
    """:func:`decay_peaks` (largest over the outputs) of many ``(eigenvalues, coefficients)``
    sets, one search per shape: each set's peaks (None stays None)."""
    out: list = [None] * len(parts)
    groups: dict = {}
    for i, part in enumerate(parts):
        if part is not None:
            groups.setdefault((part[0].shape, part[1].shape), []).append(i)
    for idx in groups.values():
        peaks = decay_peaks(
            np.concatenate([parts[i][0] for i in idx]),
            np.concatenate([parts[i][1] for i in idx]),
            per_output=False,
        )
        for i, chunk in zip(idx, np.split(peaks, np.cumsum([parts[i][0].shape[0] for i in idx]))):
            out[i] = chunk
    return out


#: Poses whose auto choices :func:`auto_at_poses` makes together (their searches' linear
#: programmes stay in memory until each pose is chosen: 1-3 MB a pose).
AUTO_BLOCK = 32


def auto_at_poses(
    lins,
    axis: str = "x",
    *,
    distance: float,
    vmax: float,
    amax: float,
    jerk: float | None = None,
    robustness: float = 0.2,
    tolerance: float = 1e-4,
) -> dict:
    """``auto``'s choice and its residuals at many poses at once: what
    :func:`~platvib.apps.move.plan.plan_move` with ``shaper="auto"`` chooses and reports as
    ``residual``, ``unshaped_residual`` and the move time, pose by pose.

    The same choice (``plan._auto_steps``, the same candidates in the same order, the same
    checks) with the work of many poses shared: one stacked eigen-decomposition; the
    unshaped residuals of every pose's variants in one certified peak search; each round of
    candidate checks (every pose's next candidate) in one; the final residuals as
    :func:`residuals_at_poses`' (no settle times, no shaped profile). The optimised
    designs stay one search per pose (:class:`~platvib.apps.move.shapers.OptimisedSearch`).

    Args:
        lins: Linear models, one per pose.
        axis: ``x``, ``y`` or ``yaw``.
        distance: Distance [m or rad].
        vmax: Speed limit [m/s].
        amax: Acceleration limit [m/s^2].
        jerk: Jerk limit [m/s^3], or None.
        robustness: Relative frequency error R the shaper must tolerate.
        tolerance: Settle tolerance and residual the tool may keep [m].

    Returns:
        ``{"unshaped_residual": (N, 3), "residual": (N, 3), "move_time_s": (N,),
        "shapers": [Shaper | None, ...], "meets": (N,) bool}`` [m, s].

    Raises:
        ArgumentError: bad limits, robustness outside [0, 0.9), tolerance too small.
        UnstableError: a pose is statically unstable.
    """
    _check_options(robustness, tolerance)
    for lin in lins:
        check_stable(lin)  # (cached on the model: a sweep has checked it already)
    unshaped = rest_to_rest(distance, vmax, amax, jerk)
    lam, beta, g, end = _stacked_move(lins, axis, unshaped)
    n = len(lins)
    shapers: list[Shaper | None] = [None] * n
    meets = np.ones(n, dtype=bool)
    for start in range(0, n, AUTO_BLOCK):
        block = range(start, min(start + AUTO_BLOCK, n))
        systems = {i: ModalSystem(lam[i], beta[i], g[i]) for i in block}
        _auto_block(systems, end, unshaped, robustness, tolerance, shapers, meets)
    out = _stacked_residuals(lam, g, end, unshaped, shapers)
    out["meets"] = meets
    return out


def _auto_block(systems: dict, end, unshaped: Profile, robustness, tolerance, shapers, meets):
    """:func:`auto_at_poses`' choices for one block of poses (``systems``: pose index ->
    its modal system), written into ``shapers`` and ``meets``."""
    block = list(systems)
    factors = np.linspace(1 - robustness, 1 + robustness, 9)
    modes = {i: shaped_modes(systems[i], unshaped, end_state=end[i]) for i in block}
    var = {i: _variants(systems[i], unshaped, robustness, factors, defer=True) for i in block}
    for i, peaks in zip(block, _peaks_of_many([var[i]._merged(var[i].coeff) for i in block])):
        var[i].unshaped = peaks
    steps, pending = {}, {}
    for i in block:
        if not modes[i]:
            continue
        base = _figures(var[i], factors, tolerance, var[i].unshaped)
        if base["meets"]:  # the unshaped move already settles within the tolerance
            continue
        steps[i] = _auto_steps(modes[i], robustness)
        pending[i] = next(steps[i])
    while pending:
        order = list(pending)
        limits = {i: np.maximum(RATIO_LIMIT * var[i].unshaped, tolerance) for i in order}
        parts = [var[i].shaped_parts(pending[i], limits[i]) for i in order]
        peaks = _peaks_of_many(parts)
        for i, s in zip(order, peaks):
            fig = None if s is None else _figures(var[i], factors, tolerance, s)
            try:
                pending[i] = steps[i].send(fig)
            except StopIteration as stop:
                del pending[i]
                chosen, rest = stop.value
                if chosen is None:  # none meets: the lowest worst ratio, as plan_move

                    def figures(c, v=var[i]):
                        return _figures(v, factors, tolerance, v.shaped(c))

                    chosen, _ = _lowest_worst(rest, figures)
                    meets[i] = False
                shapers[i] = chosen
                del steps[i]
