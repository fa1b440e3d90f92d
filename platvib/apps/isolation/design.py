"""The isolator design: search, reports and what the answer costs, in one result.

:func:`design_isolator` is the Python face of ``platvib isolate``: it prepares the problem,
searches, reports the recommended isolator beside the current one (or rigid wheels) with every
metric, names the metrics the design worsens by more than 20 % and the bounds that hold it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from platvib.analysis.excitation import DEFAULT_BAND_HZ, GroundPSD
from platvib.apps.isolation.inputs import (
    DEFAULT_BOUNDS,
    SearchBounds,
    prepare_spec,
    resolve_configurations,
)
from platvib.apps.isolation.problem import METRICS, STANDARD_GRAVITY, IsolatorProblem
from platvib.apps.isolation.report import (
    DesignReport,
    Tradeoff,
    bound_notes,
    build_report,
    direct_figures,
    fast_figures,
    model_peak,
    worsened,
    worsened_warning,
)
from platvib.apps.isolation.search import active_constraints, search, tradeoff
from platvib.errors import ArgumentError
from platvib.model.spec import ModelSpec

__all__ = ["IsolatorDesign", "design_isolator"]

#: Relative half-width of the dense cluster drawn around each true peak.
_CLUSTER = 0.03


@dataclass(frozen=True, eq=False)
class IsolatorDesign:
    """The recommended isolator and how it compares.

    Attributes:
        stiffness: Recommended stiffness [N/m].
        damping: Recommended damping [N s/m].
        damping_ratio: Its damping ratio on ``M[z_s, z_s]``.
        static_sag_m: Its static sag ``m g / k`` [m].
        objective: One of :data:`~platvib.apps.isolation.OBJECTIVES`.
        value: Worst-case objective value (true peak |ee_z/ground| [m/m], RMS ee_z [m], RMS
            acceleration [m/s^2], W_k-weighted RMS acceleration [m/s^2] or 3-D RMS tool
            displacement [m]).
        active_constraints: Constraints the answer lies on (names of ``CONSTRAINTS``).
        worst_configuration: The configuration that sets the value.
        before: The current isolator (or rigid wheels if the model had none).
        after: The recommended isolator.
        rigid: Rigid wheels.
        tradeoff: Objective against static sag over the stiffness bounds.
        bounds: The constraints.
        stiffness_range: Feasible stiffness interval [N/m].
        evaluations: Objective evaluations of the search.
        problem: The prepared problem (responses of any candidate).
        warnings: What the answer makes worse (every metric worse than ``before`` by more
            than 20 %) and bounds the objective pushes against, one sentence each.
        bound_notes: One sentence per active bound.
    """

    stiffness: float
    damping: float
    damping_ratio: float
    static_sag_m: float
    objective: str
    value: float
    active_constraints: tuple[str, ...]
    worst_configuration: str
    before: DesignReport
    after: DesignReport
    rigid: DesignReport
    tradeoff: Tradeoff
    bounds: SearchBounds
    stiffness_range: tuple[float, float]
    evaluations: int
    problem: IsolatorProblem
    warnings: tuple[str, ...] = ()
    bound_notes: tuple[str, ...] = ()

    @property
    def spec(self) -> ModelSpec:
        """The model with the recommended isolator."""
        return self.problem.spec_with(self.stiffness, self.damping)

    @property
    def mounts(self) -> str:
        """How the mounts were searched: ``scaled`` or ``symmetric``."""
        return self.problem.mount_mode

    @property
    def mount_stiffness(self) -> tuple[float, ...]:
        """Stiffness of each mount of the answer [N/m] (one value: the isolator, no mounts)."""
        iso = self.spec.isolator
        return tuple(m.stiffness for m in iso.mounts) if iso.mounts else (iso.stiffness,)

    @property
    def mount_damping(self) -> tuple[float, ...]:
        """Damping of each mount of the answer [N s/m]."""
        iso = self.spec.isolator
        if not iso.mounts:
            return (self.damping,)
        return tuple(self.damping * k / self.stiffness for k in self.mount_stiffness)

    def verification(self) -> float:
        """Relative difference between the fast response of the answer at the worst
        configuration and a fresh linearisation of the model with that isolator (for a
        rocking platform with a speed, the 3-D travelling-profile responses too)."""
        from platvib.analysis.frf import frf
        from platvib.analysis.linear import linearize

        p = self.problem
        i = p.names.index(self.worst_configuration)
        lin = linearize(self.spec, p.qs[i])
        fresh = frf(lin, p.output, p.frequency_hz).response[0]
        fast = p.response(self.stiffness, self.damping)[i]
        error = float(np.max(np.abs(fast - fresh)) / np.max(np.abs(fresh)))
        if p.has_tool3d:
            fresh3 = p.direct_tool_responses(lin)
            fast3 = p.tool_responses(self.stiffness, self.damping)[:, :, i]
            error = max(error, float(np.max(np.abs(fast3 - fresh3)) / np.max(np.abs(fresh3))))
        return error

    def responses(self):
        """Frequency responses at the worst configuration: rigid wheels, current (or None),
        recommended, on the objective's grid densified around every curve's true peak (the
        peak frequency itself included, so that a drawn curve's maximum is its true peak)."""
        from platvib.analysis.frf import FrequencyResponse, frf
        from platvib.analysis.linear import linearize

        p = self.problem
        i = p.names.index(self.worst_configuration)
        band = p.frequency_hz
        rigid_lin = linearize(p.spec.rigid(), p.qs[i])
        current_lin = None
        if self.before.stiffness is not None and p.mount_mode == "symmetric":
            current_lin = linearize(p.original_spec, p.qs[i])  # its mounts need not be equal
        peaks = [model_peak(rigid_lin, p.output, band).frequency_hz[0]]
        fast = [(self.stiffness, self.damping)]
        if current_lin is not None:
            peaks.append(model_peak(current_lin, p.output, band).frequency_hz[0])
        elif self.before.stiffness is not None:
            fast.append((self.before.stiffness, self.before.damping))
        for k, c in fast:
            peaks.append(p.true_peaks(k, c).frequency_hz[i])
        freq = dense_grid(band, peaks)

        def on_grid(k: float, c: float) -> FrequencyResponse:
            h = p.evaluator.at_rows(np.full(freq.size, i), k, c)(freq)
            return FrequencyResponse(
                frequency_hz=freq,
                response=h[None, :],
                outputs=(p.output,),
                input_name=p.input_name,
                units=("m/m",),
            )

        current = None
        if current_lin is not None:
            current = frf(current_lin, p.output, freq)
        elif self.before.stiffness is not None:
            current = on_grid(self.before.stiffness, self.before.damping)
        return frf(rigid_lin, p.output, freq), current, on_grid(self.stiffness, self.damping)

    def to_dict(self) -> dict:
        """JSON-ready dict with the keys of ``platvib isolate --json``."""
        p = self.problem
        doc = {
            "stiffness": self.stiffness,
            "damping": self.damping,
            "damping_ratio": self.damping_ratio,
            "static_sag_m": self.static_sag_m,
            "objective": self.objective,
            "value": self.value,
            "before": self.before.to_dict(),
            "after": self.after.to_dict(),
            "active_constraints": list(self.active_constraints),
            "active_bounds": list(self.bound_notes),
            "warnings": list(self.warnings),
            "rigid": self.rigid.to_dict(),
            "worst_configuration": self.worst_configuration,
            "model": p.spec.name,
            "input": p.input_name,
            "output": p.output,
            "configurations": {n: list(q) for n, q in zip(p.names, p.qs)},
            "frequency_hz": [float(p.frequency_hz[0]), float(p.frequency_hz[-1])],
            "points": int(p.frequency_hz.size),
            "peak": "true maximum over the band (grid refined with the model)",
            "floor": p.psd.label,
            "rms_band_hz": list(p.band_hz),
            "rms_points": int(p.rms_frequency_hz.size),
            "rms_half_grid_change": p.rms_convergence(self.stiffness, self.damping),
            "sprung_mass_kg": p.sprung_mass,
            "sprung_weight_n": p.weight,
            "bounds": dataclasses.asdict(self.bounds),
            "stiffness_range": list(self.stiffness_range),
            "evaluations": self.evaluations,
            "tradeoff": self.tradeoff.to_dict(),
        }
        if p.rocking:
            doc["mounts"] = p.mount_mode
            doc["mount_count"] = p.mount_count
            doc["mount_stiffness"] = list(self.mount_stiffness)
            doc["mount_damping"] = list(self.mount_damping)
        if p.has_tool3d:
            a = self.after
            doc["speed"] = p.speed
            doc["track_coherence"] = p.track_coherence
            doc["rms_ee_x_m"], doc["rms_ee_y_m"] = a.rms_ee_x_m, a.rms_ee_y_m
            doc["rms_ee_z_m"], doc["rms_3d_m"] = a.rms_ee_z_m, a.rms_3d_m
            doc["rms3d_half_grid_change"] = p.tool3d_convergence(self.stiffness, self.damping)
        return doc


def dense_grid(band_hz: np.ndarray, peaks_hz: Sequence[float], points: int = 41) -> np.ndarray:
    """A grid with a dense cluster around each peak (the peak itself included), within the
    band of ``band_hz``.

    Args:
        band_hz: The grid to densify (ascending) [Hz].
        peaks_hz: Peak frequencies [Hz].
        points: Points of each cluster (log-spaced over +-3 %).
    """
    lo, hi = band_hz[0], band_hz[-1]
    parts = [np.asarray(band_hz, dtype=float)]
    for f in peaks_hz:
        cluster = np.geomspace(f / (1 + _CLUSTER), f * (1 + _CLUSTER), points)
        parts.append(np.clip(np.append(cluster, f), lo, hi))
    return np.unique(np.concatenate(parts))


#: ``progress(stage, done, total)`` of a design: stages ``linearise``, ``search``, ``report``,
#: ``tradeoff``; ``total`` None where it is not known in advance.
Progress = Callable[[str, int, "int | None"], None]


def _reports(problem, work, had_isolator, best_k, best_c):
    """The recommended, current (or rigid-wheel) and rigid-wheel reports."""
    after = build_report(
        problem, "recommended", best_k, best_c, fast_figures(problem, best_k, best_c)
    )
    rigid = build_report(problem, "rigid wheels", None, None, direct_figures(problem, work.rigid()))
    current = work.isolator
    if had_isolator and problem.mount_mode == "symmetric":  # its mounts need not be symmetric
        c_now = problem.isolator_damping(current)
        before = build_report(
            problem, "current", current.stiffness, c_now, direct_figures(problem, work)
        )
    elif had_isolator:
        c_now = problem.isolator_damping(current)
        figs = fast_figures(problem, current.stiffness, c_now)
        before = build_report(problem, "current", current.stiffness, c_now, figs)
    else:
        before = rigid
    return before, after, rigid


def _warnings(problem, objective, before, after, active, bounds) -> tuple[str, ...]:
    """The worsened metrics (one line) and the box bounds the objective pushes against."""
    out = []
    line = worsened_warning(objective, before.label, worsened(problem, before, after))
    if line:
        out.append(line)
    pushed = [n for n in active if n != "max_sag"]  # the sag limit is the design's own
    out += bound_notes(tuple(pushed), bounds, after.static_sag_m)
    out += _current_outside(objective, before, after, bounds)
    return tuple(out)


#: Most points of the peak-search grid: the search keeps the responses of every point, about
#: 1.2 kB a point (measured, paper model: 1.2 GB at 1e6 points, 85 s), 0.12 GB at the cap.
MAX_GRID_POINTS = 100_000


def _check_points(frequency_hz) -> None:
    n = 0 if frequency_hz is None else int(np.size(frequency_hz))
    if n > MAX_GRID_POINTS:
        raise ArgumentError(
            f"{n} frequencies would need about {1.2e3 * n / 1e9:.2g} GB; at most "
            f"{MAX_GRID_POINTS} (about {1.2e3 * MAX_GRID_POINTS / 1e9:.2g} GB): the true peak "
            "is refined from the grid, so a few hundred points suffice",
            field="points",
        )


def _current_outside(objective, before, after, bounds) -> list[str]:
    """Warnings when the current isolator breaks the constraints (and so may beat the design).

    The search only looks inside ``bounds``; a current isolator outside them is no candidate,
    so the recommendation can be worse in its own objective. Both facts are said.
    """
    if before.label != "current" or before.stiffness is None:
        return []
    broken = []
    if before.static_sag_m > bounds.max_sag * (1 + 1e-9):
        broken.append(
            f"its static sag {1e3 * before.static_sag_m:.4g} mm exceeds max_sag "
            f"{1e3 * bounds.max_sag:.4g} mm"
        )
    if not bounds.k_min * (1 - 1e-9) <= before.stiffness <= bounds.k_max * (1 + 1e-9):
        broken.append(
            f"its stiffness {before.stiffness:.4g} N/m is outside [k_min, k_max] = "
            f"[{bounds.k_min:g}, {bounds.k_max:g}] N/m"
        )
    z = before.damping_ratio
    if z is not None and not bounds.zeta_min * (1 - 1e-9) <= z <= bounds.zeta_max * (1 + 1e-9):
        broken.append(
            f"its damping ratio {z:.4g} is outside [zeta_min, zeta_max] = "
            f"[{bounds.zeta_min:g}, {bounds.zeta_max:g}]"
        )
    if not broken:
        return []
    out = ["the current isolator breaks the constraints: " + "; ".join(broken)]
    field = METRICS.get(objective)
    b = getattr(before, field, None) if field else None
    a = getattr(after, field, None) if field else None
    if b is not None and a is not None and a > b:
        out.append(
            f"the recommendation is worse than the current isolator in its own objective "
            f"{objective} ({b:.4g} -> {a:.4g}) because the current isolator is outside the "
            "constraints the search keeps to (relax them to consider it)"
        )
    return out


def _problem(work: ModelSpec, configurations, bounds: SearchBounds, tell, **options):
    """The prepared problem, its reference isolator in the middle of the feasible stiffness
    range; infeasible bounds are rejected before the work (``M[z_s, z_s]`` is the sprung
    mass)."""
    from platvib.analysis.linear import linearize

    configs = resolve_configurations(work, configurations)
    probe = linearize(work, configs[0][1])
    i_s = probe.dof_names.index("z_s")
    gravity = work.gravity if work.gravity > 0 else STANDARD_GRAVITY
    k_lo, k_hi = bounds.stiffness_range(float(probe.M_full[i_s, i_s]) * gravity * (1 - 1e-9))
    return IsolatorProblem(
        work,
        configs,
        reference_stiffness=math.sqrt(k_lo * k_hi),
        progress=lambda done, total: tell("linearise", done, total),
        **options,
    )


def design_isolator(
    spec: ModelSpec,
    configurations: Sequence | None = None,
    *,
    objective: str = "peak",
    frequency_hz: np.ndarray | None = None,
    psd: GroundPSD | None = None,
    band_hz: Sequence[float] = DEFAULT_BAND_HZ,
    bounds: SearchBounds = DEFAULT_BOUNDS,
    isolator_mass: float | None = None,
    tyre_stiffness: float | None = None,
    tyre_damping: float | None = None,
    tradeoff_points: int = 25,
    grid: tuple[int, int] = (17, 11),
    mounts: str = "scaled",
    speed: float | None = None,
    track_coherence: float = 0.0,
    progress: Progress | None = None,
) -> IsolatorDesign:
    """Search the isolator stiffness and damping; the Python face of ``platvib isolate``.

    Long because of its signature and the documentation of its 17 arguments; the work is in
    :func:`_problem`, :func:`~platvib.apps.isolation.search.search`, :func:`_reports` and
    :func:`_warnings`.

    Args:
        spec: The model (with an isolator, or give ``isolator_mass``).
        configurations: Configuration names, ``(name, q)`` pairs or q vectors (default
            the model's ``default``); the worst case over them is minimised.
        objective: ``peak`` (true peak of |ee_z/ground| over the band of ``frequency_hz``),
            ``rms`` (RMS ee_z displacement on ``psd`` over ``band_hz``; in-phase ground on a
            rocking platform), ``acc`` (RMS ee_z acceleration), ``wk`` (ISO 2631-1
            W_k-weighted RMS ee_z acceleration) or ``rms3d`` (rocking platforms: 3-D RMS
            tool displacement ``sqrt(rms_x^2 + rms_y^2 + rms_z^2)`` on ``psd`` as a
            travelling profile over the wheels at ``speed``).
        frequency_hz: Grid of the peak objective and of the Bode diagrams [Hz] (default
            200 log-spaced points over 1-100 Hz); the true peak is refined from it.
        psd: The floor (default ISO 8608 class C at 1 m/s).
        band_hz: RMS integration band [Hz].
        bounds: Stiffness, damping-ratio and sag constraints.
        isolator_mass: Unsprung mass [kg] to add an isolator to a model without one.
        tyre_stiffness: Tyre stiffness [N/m] (quarter car; the tyre is given, not searched).
        tyre_damping: Tyre damping [N s/m].
        tradeoff_points: Stiffness points of the trade-off curve (0: none).
        grid: Coarse search grid (stiffness points, damping-ratio points).
        mounts: Rocking platforms: ``scaled`` (default: every mount scaled together,
            the model's stiffness ratios kept) or ``symmetric`` (one stiffness ``k / N``
            and one damping ``c / N`` for each of the N mounts). In both, ``stiffness``,
            ``damping`` and the bounds are the totals over the mounts, and the sag is
            ``m g / sum k``.
        speed: Travel speed of the travelling profile [m/s] (default the PSD's speed).
        track_coherence: Left-right track correlation coefficient in [0, 1] (default 0:
            uncorrelated tracks).
        progress: Called as ``progress(stage, done, total)`` while it works.

    Returns:
        The recommended isolator with before/after figures, warnings and the trade-off.

    Raises:
        ArgumentError: no isolator and no ``isolator_mass``, infeasible bounds, bad values.
    """
    tell = progress or (lambda stage, done, total: None)
    _check_points(frequency_hz)
    had_isolator = spec.isolator is not None
    if not isinstance(bounds, SearchBounds):
        raise ArgumentError("bounds must be a SearchBounds", field="bounds")
    work = prepare_spec(
        spec, isolator_mass=isolator_mass, tyre_stiffness=tyre_stiffness, tyre_damping=tyre_damping
    )
    problem = _problem(
        work, configurations, bounds, tell, objective=objective, frequency_hz=frequency_hz,
        psd=psd, band_hz=band_hz, mounts=mounts, speed=speed, track_coherence=track_coherence,
    )  # fmt: skip
    best, k_range = search(
        problem, bounds, grid=grid, progress=lambda done: tell("search", done, None)
    )
    c_best = problem.damping(best.stiffness, best.zeta)
    tell("report", 0, 1)
    before, after, rigid = _reports(problem, work, had_isolator, best.stiffness, c_best)
    values = problem.values(best.stiffness, c_best)
    trade = (
        tradeoff(problem, bounds, tradeoff_points, lambda d, t: tell("tradeoff", d, t))
        if tradeoff_points
        else Tradeoff(*(np.zeros(0),) * 4, feasible=np.zeros(0, dtype=bool))
    )
    active = active_constraints(best.stiffness, best.zeta, bounds, problem.weight)
    return IsolatorDesign(
        stiffness=best.stiffness,
        damping=c_best,
        damping_ratio=best.zeta,
        static_sag_m=problem.static_sag(best.stiffness),
        objective=objective,
        value=best.value,
        active_constraints=active,
        worst_configuration=problem.names[int(np.argmax(values))],
        before=before,
        after=after,
        rigid=rigid,
        tradeoff=trade,
        bounds=bounds,
        stiffness_range=k_range,
        evaluations=best.evaluations,
        problem=problem,
        warnings=_warnings(problem, objective, before, after, active, bounds),
        bound_notes=tuple(bound_notes(active, bounds, problem.static_sag(best.stiffness))),
    )
