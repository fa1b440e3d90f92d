"""A platform move at one pose: the tool's residual vibration, shaped and unshaped.

:func:`plan_move` takes a linear model, the driven axis and the move (limits, or a given
acceleration profile), designs the input shaper on the modes that reach the tool under this
move, and reports the shaped move's residual (the peak deviation of the tool from its rest
position, relative to the platform, after the profile ends), its settle time, and the same
for the unshaped move and for a jerk-limited move (ruckig) of the same duration.

Which modes are shaped: the modes' shares of the unshaped move's residual at the tool
(the norm over ``ee_x/y/z`` of each mode's free-decay coefficient); the weakest are left
out while together they carry at most 1 % of the sum. ``auto`` keeps the shortest shaper of
:data:`AUTO_CANDIDATES` (the optimised one at three bounds, sharing one linear programme per
grid length) whose residual stays under the limit (the larger of the tolerance and 5 % of
the unshaped residual) with every natural frequency scaled by each of ``1 - R ... 1 + R``
(nine factors, the damping ratios kept) and with each mode off by its own factor (32
draws), the unshaped residual taken on the same scaled model. It checks the candidates in
order of duration and designs an optimised one only when it could be the shortest left (the
closed forms cost nothing; a linear programme a few ms); the residuals of all 41 variants are
one certified peak search (:func:`~platvib.apps.move.response.decay_peaks`).
:func:`~platvib.apps.move.stacked.auto_at_poses` makes the same choice at many poses
together (``sweep --move`` with ``auto``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from platvib.analysis.linear import LinearModel
from platvib.analysis.platform_input import axis_index, platform_input_matrix
from platvib.analysis.statespace import check_stable
from platvib.apps.move.profiles import MIN_TOLERANCE_M, Profile, rest_to_rest, shaped
from platvib.apps.move.response import (
    ModalSystem,
    decay_peaks,
    end_states,
    merge_pairs,
    modal_system,
    pair_index,
)
from platvib.apps.move.shapers import DESIGNERS, Mode, OptimisedSearch, Shaper, design
from platvib.errors import ArgumentError, MissingExtraError

__all__ = [
    "MoveResult",
    "plan_move",
    "robust_ratios",
    "shaped_modes",
]

#: Residual limit relative to the unshaped move's.
RATIO_LIMIT = 0.05

#: Shapers ``auto`` chooses from: designer and options. The optimised shaper's bound on the
#: weighted residual sum is conservative (the modes' peaks rarely add up), so looser bounds
#: are tried too: each candidate is kept only if the simulated residual meets the limit.
AUTO_CANDIDATES = (
    ("zv", {}),
    ("zvd", {}),
    ("ei", {}),
    ("ei2", {}),
    ("opt", {"vtol": 0.03}),
    ("opt", {"vtol": 0.05}),
    ("opt", {"vtol": 0.065}),
)


@dataclass(frozen=True)
class MoveResult:
    """A move and what the tool does after it.

    Attributes:
        axis: ``ax``, ``ay`` or ``yaw``.
        profile: The commanded (shaped) acceleration.
        unshaped: The move without shaping.
        shaper: The shaper (None for ``none``).
        modes: The modes the shaper was designed on.
        residual: Peak |deviation| of ee_x, ee_y, ee_z after the profile ends [m].
        settle_time_s: Time after the profile's end until the tool stays within the
            tolerance (norm of the deviation) [s].
        unshaped_residual: As ``residual`` for the unshaped move [m].
        unshaped_settle_time_s: As ``settle_time_s`` for the unshaped move [s].
        robustness: ``{"factors": [...], "ratios": [...]}``: shaped / unshaped residual with
            every natural frequency scaled.
        tolerance: Settle tolerance [m].
        jerk_limited: The ruckig jerk-limited move of the same duration (dict), or None.
        warnings: What the user must know.
        system: The modal system (for time histories).
    """

    axis: str
    profile: Profile
    unshaped: Profile
    shaper: Shaper | None
    modes: tuple[Mode, ...]
    residual: np.ndarray
    settle_time_s: float
    unshaped_residual: np.ndarray
    unshaped_settle_time_s: float
    robustness: dict
    tolerance: float
    jerk_limited: dict | None
    warnings: list[str] = field(default_factory=list)
    system: ModalSystem | None = field(default=None, repr=False)

    @property
    def move_time_s(self) -> float:
        """Duration of the commanded profile [s]."""
        return self.profile.duration

    def summary(self) -> dict:
        """The JSON keys of ``platvib move`` (binding: keys may be added, never renamed)."""
        from platvib.apps.move.profiles import sampled

        fine = sampled(self.profile, 1e-3)
        shaper = self.shaper
        return {
            "axis": self.axis,
            "profile": {
                "time_s": fine.time_s.tolist(),
                "acceleration_m_s2": fine.acceleration.tolist(),
            },
            "move_time_s": self.move_time_s,
            "unshaped_move_time_s": self.unshaped.duration,
            "residual": _xyz(self.residual),
            "settle_time_s": self.settle_time_s,
            "tolerance_m": self.tolerance,
            "unshaped": {
                "residual": _xyz(self.unshaped_residual),
                "settle_time_s": self.unshaped_settle_time_s,
            },
            "residual_ratio": _ratio(self.residual, self.unshaped_residual),
            "shaper": {
                "name": shaper.name if shaper else "none",
                "times_s": shaper.times_s.tolist() if shaper else [0.0],
                "amplitudes": shaper.amplitudes.tolist() if shaper else [1.0],
                "modes_hz": [m.frequency_hz for m in self.modes] if shaper else [],
                "damping_ratios": [m.zeta for m in self.modes] if shaper else [],
                "weights": [m.weight for m in self.modes] if shaper else [],
            },
            "robustness": self.robustness,
            "jerk_limited": self.jerk_limited,
            "warnings": list(self.warnings),
        }


def _xyz(v: np.ndarray) -> dict:
    return {"ee_x_m": float(v[0]), "ee_y_m": float(v[1]), "ee_z_m": float(v[2])}


def _ratio(shaped_r: np.ndarray, unshaped_r: np.ndarray) -> float | None:
    top = float(np.max(unshaped_r))
    return float(np.max(shaped_r)) / top if top > 0 else None


def system_for(lin: LinearModel, axis: str) -> ModalSystem:
    """The modal system of the tool's deviation under a platform axis acceleration.

    Args:
        lin: The linear model.
        axis: ``x``/``ax``, ``y``/``ay`` or ``yaw``.

    Raises:
        UnstableError: the pose is statically unstable (K not positive definite: the message
            names the cause, as :func:`platvib.analysis.modes.modes`'s).
    """
    check_stable(lin)  # no mode of a statically unstable pose decays: no residual exists
    b = platform_input_matrix(lin)[:, axis_index(axis)]
    return modal_system(lin.M, lin.C, lin.K, b, lin.tool_jacobian)


def shaped_modes(
    system: ModalSystem,
    unshaped: Profile,
    share: float = 0.01,
    end_state: np.ndarray | None = None,
) -> list[Mode]:
    """The oscillating modes that carry the unshaped move's residual at the tool.

    Args:
        system: The modal system.
        unshaped: The unshaped profile.
        share: The weakest modes are left out while together they carry at most this share.
        end_state: ``system.end_state(unshaped)`` if the caller holds it.

    Returns:
        Modes ascending in frequency, ``weight`` relative to the strongest.
    """
    lam = system.eigenvalues
    end = system.end_state(unshaped) if end_state is None else end_state
    coeff = system.G * end[None, :]
    strength = np.sqrt(np.sum(np.abs(coeff) ** 2, axis=0))
    up = np.nonzero(lam.imag > 1e-9 * np.abs(lam))[0]  # one of each conjugate pair
    if up.size == 0:
        return []
    w = strength[up]
    order = np.argsort(w)
    dropped = np.cumsum(w[order]) <= share * w.sum()
    keep = np.sort(up[order[~dropped]])
    top = float(strength[keep].max())
    modes = [
        Mode(
            frequency_hz=float(abs(lam[j]) / (2 * math.pi)),
            zeta=float(-lam[j].real / abs(lam[j])),
            weight=float(strength[j] / top),
        )
        for j in keep
    ]
    return sorted(modes, key=lambda m: m.frequency_hz)


def _uniform_sets(system: ModalSystem, factors: np.ndarray) -> np.ndarray:
    """Every frequency scaled by each factor: ``(len(factors), 2n)`` scales."""
    return np.repeat(np.asarray(factors, dtype=float)[:, None], system.eigenvalues.size, axis=1)


def _independent_sets(
    system: ModalSystem, robustness: float, draws: int = 32, seed: int = 2026
) -> np.ndarray:
    """Each mode off by its own factor (conjugates alike): every mode low, every mode high,
    alternating, then seeded draws from ``{1 - R, 1 + R}`` and the band: ``(draws, 2n)``."""
    lam = system.eigenvalues
    keys, index = np.unique(np.abs(lam).round(9), return_inverse=True)  # conjugates: one key
    rng = np.random.default_rng(seed)
    lo, hi = 1 - robustness, 1 + robustness
    sets = [
        np.full(keys.size, lo),
        np.full(keys.size, hi),
        np.where(np.arange(keys.size) % 2, lo, hi),
    ]
    while len(sets) < draws:
        corner = rng.integers(0, 2, keys.size) if len(sets) % 2 else None
        sets.append(
            np.where(corner, hi, lo) if corner is not None else rng.uniform(lo, hi, keys.size)
        )
    return np.stack([f[index] for f in sets])


class _Variants:
    """The move on the model with its frequencies scaled (rows of ``scales``: ``lambda_j ->
    s_j lambda_j``, ``beta_j -> beta_j / s_j``): the unshaped residuals once, a shaper's
    residuals on the same variants at once (max over ee_x/y/z, certified peaks)."""

    def __init__(
        self, system: ModalSystem, unshaped: Profile, scales: np.ndarray, defer: bool = False
    ):
        self.lam = system.eigenvalues[None, :] * scales
        end = end_states(self.lam, system.beta[None, :] / scales, unshaped)
        self.coeff = system.G[None, :, :] * end[:, None, :]  # V x p x 2n
        self.pairs = pair_index(system.eigenvalues)
        # with defer, the caller sets the unshaped peaks (of many poses in one search)
        self.unshaped = None if defer else self._peaks(self.coeff)

    def _merged(self, coeff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.pairs is None:
            return self.lam, coeff
        return merge_pairs(self.lam, coeff, self.pairs)

    def _peaks(self, coeff: np.ndarray) -> np.ndarray:
        return decay_peaks(*self._merged(coeff), per_output=False)

    def shaped_coefficients(self, shaper: Shaper) -> np.ndarray:
        """The decay after the shaped move from the unshaped one's end state (as
        :meth:`ModalSystem.shaped_decay`), every variant."""
        t = shaper.times_s
        factor = np.exp(self.lam[:, :, None] * (t[-1] - t)) @ shaper.amplitudes
        return self.coeff * factor[:, None, :]

    def shaped(self, shaper: Shaper | None, limit: np.ndarray | None = None) -> np.ndarray | None:
        """Shaped residual per variant [m]; with ``limit``, None as soon as one variant is
        surely over it (its value at tau = 0 already is)."""
        if shaper is None:
            return self.unshaped
        parts = self.shaped_parts(shaper, limit)
        return None if parts is None else decay_peaks(*parts, per_output=False)

    def shaped_parts(self, shaper: Shaper, limit: np.ndarray | None = None):
        """The shaped decays' (eigenvalues, coefficients) for :func:`decay_peaks`, or None
        as :meth:`shaped` (one search for many poses: ``stacked._peaks_of_many``)."""
        coeff = self.shaped_coefficients(shaper)
        if limit is not None:
            at0 = np.abs(coeff.sum(axis=2).real).max(axis=1)
            if np.any(at0 > limit):
                return None
        return self._merged(coeff)


def robust_ratios(
    system: ModalSystem, unshaped: Profile, shaper: Shaper | None, factors: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Shaped and unshaped residual (max over ee_x/y/z) with every frequency scaled.

    Args:
        system: The modal system.
        unshaped: The unshaped profile.
        shaper: The shaper, or None.
        factors: Frequency scale factors.

    Returns:
        ``(shaped, unshaped)`` residuals per factor [m] (certified peaks, 1e-10).
    """
    var = _Variants(system, unshaped, _uniform_sets(system, factors))
    return var.shaped(shaper), var.unshaped


def independent_ratios(
    system: ModalSystem,
    unshaped: Profile,
    shaper: Shaper | None,
    robustness: float,
    draws: int = 32,
    seed: int = 2026,
) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`robust_ratios` with each mode off by its own factor (modal coordinates:
    ``lambda_j -> s_j lambda_j``, ``beta_j -> beta_j / s_j``, conjugates alike): every mode
    low, every mode high, alternating, then seeded draws from ``{1 - R, 1 + R}`` and the band.

    Args:
        system: The modal system.
        unshaped: The unshaped profile.
        shaper: The shaper, or None.
        robustness: R.
        draws: Number of factor sets.
        seed: Seed of the draws.
    """
    var = _Variants(system, unshaped, _independent_sets(system, robustness, draws, seed))
    return var.shaped(shaper), var.unshaped


def _passes(shaped_r: np.ndarray, unshaped_r: np.ndarray, tolerance: float) -> bool:
    return bool(np.all(shaped_r <= np.maximum(RATIO_LIMIT * unshaped_r, tolerance)))


def plan_move(
    lin: LinearModel,
    axis: str = "x",
    *,
    distance: float | None = None,
    vmax: float | None = None,
    amax: float | None = None,
    jerk: float | None = None,
    profile: Profile | None = None,
    shaper: str = "auto",
    robustness: float = 0.2,
    tolerance: float = 1e-4,
    compare_jerk_limited: bool = True,
) -> MoveResult:
    """Plan a rest-to-rest platform move at the pose of ``lin`` and predict the residual.

    Args:
        lin: The linear model at the pose.
        axis: ``x``, ``y`` or ``yaw``.
        distance: Distance [m or rad] (with vmax, amax; or give ``profile``).
        vmax: Speed limit [m/s].
        amax: Acceleration limit [m/s^2].
        jerk: Jerk limit [m/s^3], or None.
        profile: A given acceleration profile instead of the limits.
        shaper: ``none``, a designer name (:data:`~platvib.apps.move.shapers.DESIGNERS`) or
            ``auto``.
        robustness: Relative frequency error R the shaper must tolerate.
        tolerance: Settle tolerance and residual the tool may keep [m].
        compare_jerk_limited: Also give the ruckig jerk-limited move of the same duration.

    Raises:
        ArgumentError: bad limits, unknown shaper, robustness outside [0, 0.9).
        UnstableError: the pose is statically unstable.
    """
    if shaper not in ("none", "auto", *DESIGNERS):
        valid = ", ".join(("none", "auto", *DESIGNERS))
        raise ArgumentError(f"unknown shaper {shaper!r} (valid: {valid})", field="shaper")
    _check_options(robustness, tolerance)
    unshaped = profile if profile is not None else rest_to_rest(distance, vmax, amax, jerk)
    system = system_for(lin, axis)
    modes = shaped_modes(system, unshaped)
    factors = np.linspace(1 - robustness, 1 + robustness, 9)
    warnings: list[str] = []
    chosen, ratios = _choose(system, unshaped, modes, shaper, robustness, tolerance, factors)
    if shaper == "auto" and chosen is not None and not ratios["meets"]:
        warnings.append(
            f"no shaper keeps the residual under {RATIO_LIMIT:.0%} of the unshaped move (or the "
            f"tolerance) with every frequency off by +-{robustness:.0%}: the best, "
            f"{chosen.name}, reaches {max(ratios['ratios']):.1%}"
        )
    prof = unshaped if chosen is None else shaped(unshaped, chosen.times_s, chosen.amplitudes)
    decay, decay_u = system.decay(prof), system.decay(unshaped)
    residual, unshaped_residual = _final_peaks(decay, decay_u)
    jerk_limited = None
    if compare_jerk_limited and profile is None:
        jerk_limited = _jerk_limited(system, distance, vmax, amax, prof.duration, tolerance)
        if isinstance(jerk_limited, str):
            warnings.append(f"no jerk-limited comparison: {jerk_limited}")
            jerk_limited = None
    return MoveResult(
        axis=axis,
        profile=prof,
        unshaped=unshaped,
        shaper=chosen,
        modes=tuple(modes) if chosen is not None else (),
        residual=residual,
        settle_time_s=decay.settle_time(tolerance),
        unshaped_residual=unshaped_residual,
        unshaped_settle_time_s=decay_u.settle_time(tolerance),
        robustness=ratios,
        tolerance=tolerance,
        jerk_limited=jerk_limited,
        warnings=warnings,
        system=system,
    )


def _check_options(robustness: float, tolerance: float) -> None:
    """The robustness and tolerance a move is planned with, or ArgumentError."""
    if not (math.isfinite(robustness) and 0 <= robustness < 0.9):
        raise ArgumentError(f"must be in [0, 0.9), got {robustness:g}", field="robustness")
    if not (math.isfinite(tolerance) and tolerance >= MIN_TOLERANCE_M):
        raise ArgumentError(
            f"must be at least {MIN_TOLERANCE_M:g} [m], got {tolerance:g}", field="tolerance"
        )


def _final_peaks(*decays):
    """The certified peaks of decays on one set of eigenvalues, in one search."""
    lam, first = decays[0]._merged
    if all(d.eigenvalues is decays[0].eigenvalues for d in decays[1:]):
        coeff = np.stack([first] + [d._merged[1] for d in decays[1:]])
        if all(d._merged[0] is lam or np.array_equal(d._merged[0], lam) for d in decays[1:]):
            return tuple(decay_peaks(np.broadcast_to(lam, (len(decays), lam.size)), coeff))
    return tuple(d.peaks() for d in decays)


def _choose(system, unshaped, modes, shaper, robustness, tolerance, factors):
    """The shaper asked for (or auto's choice) and its robustness figures.

    The unshaped move's residual on every variant (the nine scaled models and the
    independent draws) is found once; a candidate's residuals on all of them in one search,
    skipped when a variant's residual at the profile's end already breaks the limit.
    """
    var = _variants(system, unshaped, robustness, factors)
    limit = np.maximum(RATIO_LIMIT * var.unshaped, tolerance)

    def figures(candidate, s=None):
        s = var.shaped(candidate) if s is None else s
        return _figures(var, factors, tolerance, s)

    def check(candidate):  # None: surely fails (a variant over the limit at tau = 0)
        s = var.shaped(candidate, limit)
        return None if s is None else figures(candidate, s)

    if shaper == "none" or not modes:
        return None, figures(None)
    if shaper != "auto":
        chosen = design(shaper, modes, robustness=robustness)
        return chosen, figures(chosen)
    base = figures(None)
    if base["meets"]:  # the unshaped move already settles within the tolerance
        return None, base
    return _auto(modes, robustness, check, figures)


def _variants(system, unshaped, robustness, factors, defer=False) -> _Variants:
    """The variants auto checks: the nine scaled models, then the independent draws."""
    scales = np.concatenate([_uniform_sets(system, factors), _independent_sets(system, robustness)])
    return _Variants(system, unshaped, scales, defer=defer)


def _figures(var: _Variants, factors: np.ndarray, tolerance: float, s: np.ndarray) -> dict:
    """The robustness figures of shaped residuals ``s`` on the variants of ``var``."""
    n_u = len(factors)
    u = var.unshaped
    s_r, u_r, s_i, u_i = s[:n_u], u[:n_u], s[n_u:], u[n_u:]
    return {
        "factors": factors.tolist(),
        "ratios": (s_r / np.where(u_r > 0, u_r, np.inf)).tolist(),
        "shaped_m": s_r.tolist(),
        "unshaped_m": u_r.tolist(),
        "independent_worst_ratio": float(np.max(s_i / np.where(u_i > 0, u_i, np.inf))),
        "meets": _passes(s_r, u_r, tolerance) and _passes(s_i, u_i, tolerance),
    }


def _auto(modes, robustness, check, figures, search=None):
    """The shortest candidate of :data:`AUTO_CANDIDATES` that meets the limits, else the
    one with the lowest worst ratio (:func:`_auto_steps` driven by ``check`` one candidate
    at a time).

    Args:
        search: The optimised designs' search on ``modes`` (None: a new one).
    """
    steps = _auto_steps(modes, robustness, search)
    try:
        candidate = next(steps)
        while True:
            candidate = steps.send(check(candidate))
    except StopIteration as stop:
        chosen, rest = stop.value
    return (chosen, rest) if chosen is not None else _lowest_worst(rest, figures)


def _auto_steps(modes, robustness, search=None):
    """The candidates ``auto`` checks, in order: a generator that yields each candidate and
    is sent its check's figures (None: it surely fails); it returns ``(chosen, figures)``,
    or ``(None, candidates)`` (every candidate, for :func:`_lowest_worst`) if none meets.

    In order of duration, without designing what cannot be chosen: the closed forms first
    (they cost nothing); an optimised shaper at the loosest bound (the shortest of them) is
    searched only up to the shortest closed form not yet checked, the next bound only if it
    fails; the optimised designs share their linear programmes
    (:class:`~platvib.apps.move.shapers.OptimisedSearch`). As a generator, the checks of
    many poses can be made together (:func:`~platvib.apps.move.stacked.auto_at_poses`).
    """
    closed = sorted(
        (
            design(name, modes, robustness=robustness, **kw)
            for name, kw in AUTO_CANDIDATES
            if name != "opt"
        ),
        key=lambda s: s.duration,
    )
    vtols = sorted({kw["vtol"] for name, kw in AUTO_CANDIDATES if name == "opt"}, reverse=True)
    if search is None:
        search = OptimisedSearch(modes, robustness=robustness)
    tried: list[Shaper] = []
    pending, i = None, 0
    while True:
        bound = closed[0].duration if closed else None
        if pending is None and i < len(vtols):
            pending = search.shortest(vtols[i], shorter_than=bound)
            if pending is not None:
                i += 1
        if pending is not None and (bound is None or pending.duration < bound):
            candidate, pending = pending, None
        elif closed:
            candidate = closed.pop(0)
        else:
            break
        if any(candidate is t for t in tried):  # two bounds on one grid: the same shaper
            continue
        tried.append(candidate)
        fig = yield candidate
        if fig is not None and fig["meets"]:
            return candidate, fig
    # none meets the limits: every candidate
    everything = list(tried) + [search.shortest(v) for v in vtols[i:]]
    if pending is not None:
        everything.append(pending)
    return None, everything


def _lowest_worst(candidates, figures):
    """Of candidates none of which meets the limits, the one with the lowest worst ratio
    (the shortest of equals) and its figures."""
    best = None
    for candidate in sorted(candidates, key=lambda s: s.duration):
        fig = figures(candidate)
        if best is None or max(fig["ratios"]) < max(best[1]["ratios"]):
            best = (candidate, fig)
    return best


def _jerk_limited(system, distance, vmax, amax, duration, tolerance) -> dict | str:
    """The ruckig move within vmax/amax whose jerk makes it last ``duration``: its residual;
    or, where there is none, why."""
    from platvib.apps.move.jerk import ruckig_profile

    try:
        found = ruckig_profile(distance, vmax, amax, duration)
    except MissingExtraError as exc:
        return str(exc)
    if found is None:
        return "no jerk limit gives the shaped move's duration within the limits"
    prof, jerk = found
    decay = system.decay(prof)
    return {
        "jerk_m_s3": jerk,
        "move_time_s": prof.duration,
        "residual": _xyz(decay.peaks()),
        "settle_time_s": decay.settle_time(tolerance),
    }
