"""A controller designed on the model and evaluated over the workspace, against the best
passive isolator under the same sag limit; the Pareto front of tool RMS against force.

The passive baseline is the isolator optimiser of :mod:`platvib.apps.isolation`
(``objective="rms"``: worst-case RMS tool displacement on the same floor and band, the
sag limit the model's own static sag), evaluated with the same H2 figures as the active
loops. Every figure is a worst case over the configurations.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from platvib.analysis.linear import linearize
from platvib.apps.control.designs import SKYHOOK_SENSORS, ClippedSkyhook, Weights, lqg, skyhook
from platvib.apps.control.evaluate import Figures, figures, transmissibility
from platvib.apps.control.loop import Controller, passive_controller
from platvib.apps.control.plant import DEFAULT_BAND_HZ, ActivePlant
from platvib.apps.control.registry import controller_kind, controller_names, register_controller
from platvib.apps.control.schedule import FrequencySchedule, GridSchedule, joints_that_matter
from platvib.errors import ArgumentError
from platvib.model.actuator import Actuator
from platvib.model.damping import damping_coefficient, reference_mass

__all__ = [
    "CONTROLLERS",
    "SCHEDULES",
    "ControlSettings",
    "ParetoFront",
    "WorkspaceResult",
    "best_passive",
    "design_controller",
    "evaluate_workspace",
    "node_design",
    "pareto",
]

SCHEDULES = ("none", "grid", "observer")
STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class ControlSettings:
    """What to design and on which floor.

    Attributes:
        controller: One of :data:`CONTROLLERS`.
        psd: The floor (an ISO 8608 class at a speed).
        band_hz: Band of the statistics [Hz].
        skyhook_damping: ``c_sky`` [N s/m] (default: ``2 sqrt(k m_s)``, a skyhook ratio of 1).
        weights: LQG weights.
        force_rms: Target RMS actuator force at the design configuration [N]: the
            skyhook damping or the LQG force weight is tuned to it (None: as given).
        schedule: One of :data:`SCHEDULES`.
        grid_points: Grid nodes per scheduled joint.
        observer_error: Relative error of the observer's frequency estimate.
        semi_active_range: ``(c_min, c_max)`` of the variable damper [N s/m] (total).
        actuator: Actuator and sensors (default the model's, else the defaults).
        skyhook_sensor: The skyhook's velocity: ``"accelerometer"`` (the platform
            accelerometer with its noise, leaky-integrated) or ``"ideal"``.
        discrete: Run the LQG designed in discrete time on the sampled plant
            (:func:`~platvib.apps.control.discrete.dlqg`, at the design configuration)
            instead of the continuous design by Tustin's rule: it gives the sampled figures.
    """

    controller: str = "lqr"
    psd: object = None
    band_hz: tuple[float, float] = DEFAULT_BAND_HZ
    skyhook_damping: float | None = None
    weights: Weights = Weights()
    force_rms: float | None = None
    schedule: str = "none"
    grid_points: int = 5
    observer_error: float = 0.0
    semi_active_range: tuple[float, float] = (0.0, math.inf)
    actuator: Actuator | None = None
    skyhook_sensor: str = "accelerometer"
    discrete: bool = False

    def __post_init__(self) -> None:
        kind = controller_kind(self.controller)  # refuses an unregistered name
        if self.skyhook_sensor not in SKYHOOK_SENSORS:
            raise ArgumentError(
                f"unknown skyhook sensor {self.skyhook_sensor!r} "
                f"(valid: {', '.join(SKYHOOK_SENSORS)})",
                field="skyhook_sensor",
            )
        if self.schedule not in SCHEDULES:
            raise ArgumentError(
                f"unknown schedule {self.schedule!r} (valid: {', '.join(SCHEDULES)})",
                field="schedule",
            )
        with_model = " or ".join(f"controller={n!r}" for n in controller_names(model_based=True))
        if self.discrete and (not kind.model_based or self.schedule != "none"):
            raise ArgumentError(
                f"the discrete-time design is a fixed model-based law ({with_model}, "
                "schedule='none')",
                field="discrete",
            )
        if self.schedule != "none" and not kind.model_based:
            raise ArgumentError(
                f"scheduling applies to {with_model} (the other laws have no model inside)",
                field="schedule",
            )
        if self.force_rms is not None and not (
            self.force_rms > 0 and math.isfinite(self.force_rms)
        ):
            raise ArgumentError(f"must be > 0 [N], got {self.force_rms!r}", field="force_rms")
        if self.psd is None:
            from platvib.analysis.excitation import iso8608

            object.__setattr__(self, "psd", iso8608("C", 1.0))


def _plant(spec, q, settings: ControlSettings):
    lin = linearize(spec, q)
    core = ActivePlant.from_linear(lin, settings.actuator)
    return core, core.shaped(settings.psd, settings.band_hz)


def _default_skyhook(core: ActivePlant) -> float:
    lin = core.lin
    i_s = lin.dof_names.index("z_s")
    return damping_coefficient(1.0, lin.spec.isolator.stiffness, reference_mass(lin.M_full, i_s))


def _tune(make, target: float, lo: float, hi: float, shaped, decreasing: bool):
    """Bisect (in log) the parameter of ``make`` for an RMS force ``target`` [N]."""

    def force(p):
        ok, fig = figures(shaped, make(p))
        return fig.force_rms_n if ok else math.inf

    f_lo, f_hi = force(lo), force(hi)
    reach = (min(f_lo, f_hi), max(f_lo, f_hi))
    if not reach[0] <= target <= reach[1]:
        raise ArgumentError(
            f"an RMS force of {target:g} N is outside the reach {reach[0]:.4g}-{reach[1]:.4g} N "
            "of this controller at the design configuration",
            field="force_rms",
        )
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        if (force(mid) > target) == decreasing:
            lo = mid
        else:
            hi = mid
        if hi / lo < 1 + 1e-4:
            break
    return make(math.sqrt(lo * hi))


def design_controller(core: ActivePlant, shaped, settings: ControlSettings) -> Controller:
    """The controller of ``settings`` designed on one configuration's plant.

    Args:
        core: The plant.
        shaped: Its shaped form on the floor.
        settings: What to design.

    Returns:
        A linear controller (the semi-active law's linear part is its ideal skyhook).
    """
    return controller_kind(settings.controller).design(core, shaped, settings)


# The built-in controllers (the table: platvib.apps.control.registry), in the order the
# command line lists them. Each is design(core, shaped, settings) -> Controller.


@register_controller("passive", summary="the best passive isolator: no actuator force")
def _design_passive(core, shaped, settings) -> Controller:
    return passive_controller(core.m)


@register_controller("skyhook", summary="skyhook damping on the platform's absolute velocity")
def _design_skyhook(core, shaped, settings) -> Controller:
    c0 = settings.skyhook_damping or _default_skyhook(core)
    sensor = settings.skyhook_sensor
    if settings.force_rms is None:
        return skyhook(core, c0, sensor)
    return _tune(
        lambda c: skyhook(core, c, sensor),
        settings.force_rms,
        c0 * 1e-4,
        c0 * 1e2,
        shaped,
        False,
    )


@register_controller(
    "semi-active", linear=False, summary="clipped skyhook: a variable damper, by simulation"
)
def _design_semi_active(core, shaped, settings) -> Controller:
    # the law's linear part, its ideal skyhook (the clipped law is evaluated by simulation)
    return skyhook(core, settings.skyhook_damping or _default_skyhook(core), "ideal")


@register_controller("lqr", model_based=True, summary="LQG: LQR and a Kalman filter")
def _design_lqr(core, shaped, settings) -> Controller:
    w = settings.weights
    if settings.force_rms is None:
        return lqg(shaped, w)
    from platvib.apps.control.designs import passive_references

    ref = passive_references(shaped)

    def make(r):
        return lqg(shaped, dataclasses.replace(w, force=r), ref)

    return _tune(make, settings.force_rms, 1e-5, 1e3, shaped, True)


#: The registered controllers once the package is loaded (the table is the truth).
CONTROLLERS = controller_names()


def best_passive(spec, configs, settings: ControlSettings):
    """The best passive isolator under the model's sag limit (the isolator optimiser).

    Args:
        spec: The model (with an isolator).
        configs: ``(name, q)`` configurations.
        settings: What to design and on which floor (:class:`ControlSettings`).

    Returns:
        ``(spec with that isolator, its design)``.
    """
    from platvib.apps.isolation import SearchBounds, design_isolator

    lin = linearize(spec, configs[0][1])
    i_s = lin.dof_names.index("z_s")
    g = spec.gravity if spec.gravity > 0 else STANDARD_GRAVITY
    sag = lin.M_full[i_s, i_s] * g / spec.isolator.stiffness
    bounds = SearchBounds(max_sag=sag * (1 + 1e-9), k_min=min(1e3, spec.isolator.stiffness))
    design = design_isolator(
        spec,
        configs,
        objective="rms",
        psd=settings.psd,
        band_hz=settings.band_hz,
        bounds=bounds,
        tradeoff_points=0,
    )
    passive = spec.with_isolator(
        stiffness=design.stiffness, damping=design.damping, damping_ratio=None
    )
    return passive, design


@dataclass(frozen=True, eq=False)
class WorkspaceResult:
    """A controller over the configurations, beside the best passive isolator.

    Attributes:
        settings: What was designed.
        names: Configuration names.
        q: Configurations [rad or m], one row each.
        stable: Closed-loop stability per configuration.
        figures: Figures per configuration (None where unstable).
        passive: The best passive isolator's figures per configuration.
        passive_design: ``{"stiffness", "damping", "damping_ratio", "static_sag_m"}``.
        frequency_hz: Grid of the transmissibilities [Hz].
        transmissibility: ``ee_z / ground`` of the closed loop at the first configuration.
        transmissibility_passive: The same for the best passive isolator.
        info: Design figures (skyhook damping, weight, scheduled joints ...).
        warnings: What a user must know (unstable or worse-than-passive configurations).
    """

    settings: ControlSettings
    names: tuple[str, ...]
    q: np.ndarray
    stable: np.ndarray
    figures: tuple
    passive: tuple
    passive_design: dict
    frequency_hz: np.ndarray
    transmissibility: np.ndarray
    transmissibility_passive: np.ndarray
    info: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    sampled: tuple = ()
    actuator: Actuator | None = None

    @property
    def sampled_stable(self) -> bool | None:
        """The loop run at the sample rate is stable at every configuration (None: no
        sampled figures, e.g. the semi-active law)."""
        if not self.sampled:
            return None
        return self.closed_loop_stable and all(f is not None for f in self.sampled)

    def headline(self) -> Figures | None:
        """The figures a user reads first: the sampled loop's where it exists (the loop the
        controller runs), else the continuous design's; None where either is unstable."""
        if self.sampled:
            return self.sampled_worst() if self.closed_loop_stable else None
        return self.worst()

    def limit_checks(self) -> dict | None:
        """3 x the headline RMS force and stroke against the actuator's limits (None: the
        passive baseline, which uses no actuator, or an unstable loop)."""
        fig = self.headline()
        act = self.actuator
        if fig is None or act is None or self.settings.controller == "passive":
            return None
        return {
            "force_limit_n": act.force_limit,
            "stroke_limit_m": act.stroke_limit,
            "force_3sigma_n": 3.0 * fig.force_rms_n,
            "stroke_3sigma_m": 3.0 * fig.stroke_rms_m,
            "force_ok": bool(3.0 * fig.force_rms_n <= act.force_limit),
            "stroke_ok": bool(3.0 * fig.stroke_rms_m <= act.stroke_limit),
        }

    def sampled_worst(self) -> Figures | None:
        """Worst figures of the sampled-data loops the controller runs at its sample rate
        (:func:`~platvib.apps.control.timedomain.sampled_figures`), None if any is unstable
        or the law is not linear."""
        if not self.sampled or any(f is None for f in self.sampled):
            return None
        return Figures.worst(self.sampled)

    @property
    def closed_loop_stable(self) -> bool:
        """True only if the loop is stable at every configuration."""
        return bool(np.all(self.stable))

    def worst(self) -> Figures | None:
        """Worst figures over the configurations (None if unstable somewhere)."""
        return Figures.worst(self.figures) if self.closed_loop_stable else None

    def passive_worst(self) -> Figures:
        """Worst figures of the best passive isolator."""
        return Figures.worst(self.passive)

    def unstable(self) -> list[str]:
        """Configurations where the closed loop is unstable."""
        return [n for n, s in zip(self.names, self.stable) if not s]

    def worse_than_passive(self) -> list[str]:
        """Stable configurations where the tool RMS exceeds the passive isolator's there."""
        return [
            n
            for n, f, p in zip(self.names, self.figures, self.passive)
            if f is not None and f.tool_rms_m > p.tool_rms_m
        ]

    def to_dict(self) -> dict:
        """JSON-ready dict with the binding keys of ``platvib control --json``."""
        worst = self.worst()
        return {
            "controller": self.settings.controller,
            "schedule": self.settings.schedule,
            "discrete": self.settings.discrete,
            "configurations": len(self.names),
            "closed_loop_stable": self.closed_loop_stable,
            "worst": worst.to_dict() if worst else None,
            "passive_worst": self.passive_worst().to_dict(),
            "worst_sampled": self.sampled_worst().to_dict() if self.sampled_worst() else None,
            "sampled_loop_stable": self.sampled_stable,
            "sample_rate_hz": self.actuator.sample_rate if self.actuator else None,
            "headline": self.headline().to_dict() if self.headline() else None,
            "headline_loop": "sampled" if self.sampled else "continuous",
            "actuator_limits": self.limit_checks(),
            "unstable_configurations": self.unstable(),
            "worse_than_passive": self.worse_than_passive(),
            "passive_design": self.passive_design,
            "floor": getattr(self.settings.psd, "label", str(self.settings.psd)),
            "band_hz": list(self.settings.band_hz),
            "frequency_hz": self.frequency_hz.tolist(),
            "transmissibility": np.abs(self.transmissibility).tolist(),
            "transmissibility_passive": np.abs(self.transmissibility_passive).tolist(),
            "info": self.info,
            "warnings": list(self.warnings),
        }


def node_design(spec, settings: ControlSettings, info: dict):
    """``q -> Controller``: the LQG at a configuration with the design point's weight and
    scales (the same physical cost at every node of a schedule).

    Args:
        spec: The model.
        settings: What is designed.
        info: The design point's controller info (its ``weight`` and ``references``).
    """
    weights = dataclasses.replace(settings.weights, force=info.get("weight", 1.0))
    references = info.get("references")

    def make(q):
        _, shaped = _plant(spec, q, settings)
        return lqg(shaped, weights, references)

    return make


def _controllers(spec, configs, settings, core0, shaped0):
    """A function ``(index, lin) -> Controller`` for the schedule, and design info."""
    fixed = design_controller(core0, shaped0, settings)
    info = dict(fixed.info)
    q0 = configs[0][1]
    if settings.schedule == "none":
        return (lambda i, lin: fixed), info

    make = node_design(spec, settings, info)
    joints = joints_that_matter(spec, q0, count=2 if settings.schedule == "grid" else 1)
    info["scheduled_joints"] = joints
    if settings.schedule == "grid":
        sched = GridSchedule.design(spec, q0, make, joints, settings.grid_points)
        return (lambda i, lin: sched.controller_at(lin.q)), info
    sched = FrequencySchedule.design(
        spec, q0, joints[0], make, observer_error=settings.observer_error
    )
    info["observer_error"] = settings.observer_error
    info["observer_tuning"] = (
        "model-based over the workspace: the linear model's dominant frequency times "
        "(1 + observer_error); the stiffness observer (EKF) runs in the loop only in the "
        "time-domain simulation (simulate_moving_arm)"
    )
    return (lambda i, lin: sched.controller_at(sched.estimate(lin))), info


def evaluate_workspace(
    spec,
    settings: ControlSettings = ControlSettings(),
    configurations: Sequence | None = None,
    *,
    frequency_hz: np.ndarray | None = None,
    passive: tuple | None = None,
) -> WorkspaceResult:
    """Design at the first configuration and evaluate over all (the ``platvib control`` face).

    Args:
        spec: The model (with an isolator).
        settings: Controller, floor, schedule.
        configurations: Names, ``(name, q)`` pairs or q vectors (default ``default``).
        frequency_hz: Grid of the transmissibilities (default 200 log points 0.5-100 Hz).
        passive: A precomputed :func:`best_passive` result to reuse.

    Returns:
        The result with the worst cases and the configurations where the design fails.
    """
    from platvib.apps.isolation import resolve_configurations

    configs = resolve_configurations(spec, configurations)
    if spec.isolator is None:
        raise ArgumentError(
            "active isolation needs an [isolator]", file=spec.source, field="isolator"
        )
    freq = np.geomspace(0.5, 100.0, 200) if frequency_hz is None else np.asarray(frequency_hz)
    spec_p, design = passive if passive is not None else best_passive(spec, configs, settings)
    if settings.controller == "passive":  # the baseline itself, not the model's isolator
        spec = spec_p
    core0, shaped0 = _plant(spec, configs[0][1], settings)
    controller_at, info = _controllers(spec, configs, settings, core0, shaped0)
    stable, figs, sampled, eq_first = _evaluate_configs(
        spec, configs, settings, controller_at, info
    )
    pfigs = []
    for _, q in configs:
        pcore, pshaped = _plant(spec_p, q, settings)
        pfigs.append(figures(pshaped, passive_controller(pcore.m))[1])
    pcore0, _ = _plant(spec_p, configs[0][1], settings)
    ctrl0 = controller_at(0, core0.lin)
    if eq_first is not None:
        ctrl0 = eq_first.controller
        info["semi_active_method"] = (
            "statistical linearisation of the clipped damper (Gaussian velocities); its RMS "
            "force is an upper estimate"
        )
        info["force_rms_lower_n_design_point"] = eq_first.force_rms_lower_n
    result = WorkspaceResult(
        settings=settings,
        names=tuple(n for n, _ in configs),
        q=np.array([q for _, q in configs], dtype=float),
        stable=np.array(stable, dtype=bool),
        figures=tuple(figs),
        sampled=tuple(sampled),
        passive=tuple(pfigs),
        passive_design={
            "stiffness": float(design.stiffness),
            "damping": float(design.damping),
            "damping_ratio": float(design.damping_ratio),
            "static_sag_m": float(design.static_sag_m),
        },
        frequency_hz=freq,
        transmissibility=transmissibility(core0, ctrl0, freq),
        transmissibility_passive=transmissibility(pcore0, passive_controller(pcore0.m), freq),
        info=_jsonable(info),
        actuator=core0.actuator,
    )
    return dataclasses.replace(result, warnings=tuple(_warnings(result)))


def _evaluate_configs(spec, configs, settings, controller_at, info):
    """Stability and figures of the controller (and its sampled loop) per configuration;
    the ideal skyhook's worst case and the semi-active equivalent go into ``info``."""
    from platvib.apps.control.timedomain import sampled_figures

    stable, figs, sampled, ideal, eq_list, eq_first = [], [], [], [], [], None
    measured_skyhook = settings.controller == "skyhook" and settings.skyhook_sensor != "ideal"
    run = None  # the controller the sampled loop runs (None: the continuous one, by Tustin)
    if settings.discrete:
        from platvib.apps.control.discrete import dlqg

        weights = dataclasses.replace(settings.weights, force=info.get("weight", 1.0))
        run = dlqg(_plant(spec, configs[0][1], settings)[1], weights, info.get("references"))
        info["sampled_controller"] = "discrete-time LQG designed on the sampled plant"
    for i, (_, q) in enumerate(configs):
        core, shaped = _plant(spec, q, settings)
        if settings.controller == "semi-active":
            ok, fig, eq = _semi_active(core, shaped, settings, eq_list[-1] if eq_list else None)
            eq_list.append(eq.gains)
            eq_first = eq_first or eq
        else:
            ctrl = controller_at(i, core.lin)
            ok, fig = figures(shaped, ctrl)
            sampled.append(sampled_figures(shaped, run or ctrl) if ok else None)
            if measured_skyhook:
                c_sky = ctrl.info["skyhook_damping"]
                ideal.append(figures(shaped, skyhook(core, c_sky, "ideal"))[1])
        stable.append(ok)
        figs.append(fig)
    if ideal and all(f is not None for f in ideal):
        info["ideal_skyhook_worst"] = Figures.worst(ideal).to_dict()
        info["skyhook_sensor_note"] = (
            "the skyhook reads the platform accelerometer through a leaky integrator; "
            "ideal_skyhook_worst is the same damping on the ideal absolute velocity"
        )
    return stable, figs, sampled, eq_first


def _semi_active(core, shaped, settings, start=None):
    """The clipped skyhook by statistical linearisation (:mod:`.semiactive`): ``(stable,
    figures, equivalent damper)``."""
    from platvib.apps.control.semiactive import equivalent_damper

    c0 = settings.skyhook_damping or _default_skyhook(core)
    law = ClippedSkyhook(c0, *settings.semi_active_range)
    eq = equivalent_damper(shaped, law, start=start)
    return True, eq.figures, eq


def _jsonable(info: dict) -> dict:
    out = {}
    for k, v in info.items():
        if isinstance(v, dict):
            out[k] = _jsonable(v)
        elif isinstance(v, (np.floating, np.integer)):
            out[k] = float(v)
        else:
            out[k] = v
    return out


def _some(names: list[str], count: int = 5) -> str:
    return ", ".join(names[:count]) + (", ..." if len(names) > count else "")


def _warnings(res: WorkspaceResult) -> list[str]:
    out = []
    if res.sampled and res.closed_loop_stable and res.sampled_worst() is None:
        rate = f"its {res.actuator.sample_rate:g} Hz" if res.actuator else "its"
        bad = [n for n, f in zip(res.names, res.sampled) if f is None]
        out.append(
            f"the controller is stable in continuous time but UNSTABLE at {len(bad)} of "
            f"{len(res.names)} configurations ({_some(bad)}) when run at {rate} sample rate: "
            "the continuous figures do not hold"
        )
    bad = res.unstable()
    if bad:
        out.append(
            f"the closed loop is unstable at {len(bad)} of {len(res.names)} "
            f"configurations ({_some(bad)})"
        )
    worse = res.worse_than_passive()
    if worse:
        out.append(
            f"the tool RMS is worse than the best passive isolator's at {len(worse)} "
            f"configurations ({_some(worse)})"
        )
    low = float(np.abs(res.transmissibility[0]))
    if abs(low - 1.0) > 0.2:
        out.append(
            f"at {res.frequency_hz[0]:g} Hz the tool moves {low:.3g} x the ground (a passive "
            "isolator follows it: 1): below the band the actuator strokes against the floor's "
            "slow undulation, which the band-limited RMS figures do not count"
        )
    checks = res.limit_checks()
    if checks is not None:
        if not checks["force_ok"]:
            out.append(
                f"3 x the RMS force ({checks['force_3sigma_n']:.4g} N) exceeds the actuator's "
                f"force limit {checks['force_limit_n']:g} N: it will saturate and the linear "
                "figures are optimistic (tune to it with force_rms=)"
            )
        if not checks["stroke_ok"]:
            out.append(
                f"3 x the RMS stroke ({1e3 * checks['stroke_3sigma_m']:.4g} mm) exceeds the "
                f"actuator's stroke limit {1e3 * checks['stroke_limit_m']:.4g} mm: the design "
                "is not feasible with this actuator"
            )
    return out


@dataclass(frozen=True, eq=False)
class ParetoFront:
    """Tool RMS against RMS force over the LQG force weight, at one configuration.

    Attributes:
        weight: Force weights R, ascending.
        tool_rms_m: Tool RMS per weight [m].
        force_rms_n: RMS actuator force per weight [N].
        passive_tool_rms_m: The passive loop's tool RMS at that configuration [m].
    """

    weight: np.ndarray
    tool_rms_m: np.ndarray
    force_rms_n: np.ndarray
    passive_tool_rms_m: float

    def monotone(self) -> bool:
        """True when more force always buys a lower tool RMS along the front."""
        order = np.argsort(self.force_rms_n)
        return bool(np.all(np.diff(self.tool_rms_m[order]) < 0))

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "weight": self.weight.tolist(),
            "tool_rms_m": self.tool_rms_m.tolist(),
            "force_rms_n": self.force_rms_n.tolist(),
            "passive_tool_rms_m": self.passive_tool_rms_m,
        }


def pareto(
    spec, q=None, settings: ControlSettings = ControlSettings(), weights=None
) -> ParetoFront:
    """The LQG Pareto front (tool RMS vs RMS force) over the force weight at ``q``.

    Args:
        spec: The model (with an isolator).
        q: The configuration (default: the model's default).
        settings: What to design and on which floor (:class:`ControlSettings`).
        weights: Force weights R (default 16 values 1e-3-1e2).
    """
    from platvib.apps.control.designs import passive_references

    r = np.geomspace(1e-3, 1e2, 16) if weights is None else np.sort(np.asarray(weights, float))
    _, shaped = _plant(spec, q, settings)
    ref = passive_references(shaped)
    tool, force = [], []
    for value in r:
        ctrl = lqg(shaped, dataclasses.replace(settings.weights, force=float(value)), ref)
        ok, fig = figures(shaped, ctrl)
        tool.append(fig.tool_rms_m if ok else math.nan)
        force.append(fig.force_rms_n if ok else math.nan)
    return ParetoFront(r, np.array(tool), np.array(force), ref["tool"])
