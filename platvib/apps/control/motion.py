"""The closed loop while the arm moves: the nonlinear simulator along a joint trajectory.

The arm's joint references follow a C2 trajectory from ``q_start`` to ``q_end``
(:class:`platvib.apps.simulate.moving.JointTrajectory`); the elastic joints are springs and
dampers about the reference with a feedforward torque, so the arm's own inertial and
Coriolis forces and the change of the gravity equilibrium are in the dynamics (Pinocchio's
RNEA and CRBA, :class:`platvib.apps.simulate.moving.MovingArm`). The platform sits on its
isolator with the actuator, on the ISO 8608 floor; the controller runs at its sample rate
with the actuator lag, saturation and sensor noise (:mod:`.runner`).

The record is cut into ``knots`` segments. In each, the exact (exponential) part of the
integrator is the linear model at the reference configuration of the segment's midpoint,
and the controller is the fixed design (schedule ``none``), the grid-scheduled one at that
configuration (``grid``) or the one the stiffness observer's running estimate selects
(``observer``, :mod:`.adaptive`). The damping rule ``c = 2 zeta sqrt(k M_ii(q))`` is
evaluated along the path (interpolated between the segments' configurations).

**The vibration part.** The tool's motion is the rigid-body motion of the trajectory,
plus the elastic response to the motion (the arm's inertial forces, the controller's
reaction to them) and the response to the floor and sensor noise. The same run is
repeated on a still floor without sensor noise (same trajectory, same controllers, same
probe); the vibration is the difference of the two tool records. Its RMS is reported
beside the linear prediction along the path: the time average of the frozen-pose RMS^2
of the sampled-data loop (:func:`~platvib.apps.control.timedomain.sampled_figures`) over
the segments.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from platvib.apps.control.adaptive import ProbeSettings
from platvib.apps.control.evaluate import Figures
from platvib.apps.control.plant import ActivePlant
from platvib.apps.control.registry import controller_kind
from platvib.apps.control.runner import Loop, Segment, check_sample_rate, run_segments
from platvib.apps.control.timedomain import (
    ClosedLoopSimulation,
    _result,
    check_duration,
    floor_profile,
    sampled_figures,
)
from platvib.apps.control.workspace import ControlSettings, _controllers
from platvib.errors import ArgumentError

__all__ = ["MAX_MOVING_SAMPLES", "MovingArmSimulation", "simulate_moving_arm"]

#: Most samples of a moving-arm simulation (or one with the observer schedule), for its
#: memory and time: about 1.6 kB a sample (measured, observer schedule, paper model: 0.5 GB
#: at the cap) and a few ms a sample with the observer (minutes at the cap).
MAX_MOVING_SAMPLES = 300_000


@dataclass(frozen=True, eq=False)
class MovingArmSimulation:
    """A closed-loop record while the arm moves.

    Attributes:
        simulation: The record; its ``tool_m`` and figures are the vibration part (the
            run minus the same run on a still floor, module docstring).
        knot_time_s: Midpoint time of each segment [s].
        knot_q: Arm reference configuration of each segment, one row each.
        predicted_tool_rms_m: Sampled-loop tool RMS at each segment's configuration, frozen
            [m] (None where that loop is unstable).
        predicted: The linear prediction along the path (time average of the frozen-pose
            mean squares over the kept samples), or None if a segment's loop is unstable.
        schedule: The schedule the controller followed.
        tool_total_m: Tool ee_z of the run, from its start position [m].
        tool_still_floor_m: Tool ee_z of the same run on a still floor [m].
        tool_rigid_m: Tool ee_z of the reference configuration (the rigid-body motion) [m].
        linear: True for the frozen-time linear plant (no nonlinear dynamics).
        observer: What the stiffness observer did (``observer`` schedule), else None.
    """

    simulation: ClosedLoopSimulation
    knot_time_s: np.ndarray
    knot_q: np.ndarray
    predicted_tool_rms_m: list
    predicted: Figures | None
    schedule: str
    tool_total_m: np.ndarray
    tool_still_floor_m: np.ndarray
    tool_rigid_m: np.ndarray
    linear: bool
    observer: dict | None = field(default=None)

    def to_dict(self) -> dict:
        """JSON-ready summary (no arrays)."""
        sim = self.simulation
        keep = sim.time_s >= sim.settle_s
        elastic = self.tool_still_floor_m - self.tool_rigid_m
        out = sim.to_dict()
        out.update(
            {
                "moving_arm": True,
                "schedule": self.schedule,
                "vibration": "tool minus the same run on a still floor without sensor noise",
                "predicted": self.predicted.to_dict() if self.predicted else None,
                "predicted_along_path": "time average of the frozen-pose sampled-loop RMS^2",
                "tool_rms_over_predicted": (
                    sim.figures.tool_rms_m / self.predicted.tool_rms_m if self.predicted else None
                ),
                "motion_induced_peak_m": float(np.abs(elastic[keep]).max()),
                "rigid_tool_travel_m": float(np.ptp(self.tool_rigid_m)),
                "knots": len(self.knot_time_s),
                "observer": self.observer,
            }
        )
        return out


class _Path:
    """The moving arm's dynamics, reference and damping along a record."""

    def __init__(self, spec, lin0, trajectory, times, knot_t, knot_c, feedforward):
        from platvib.apps.simulate import Simulator
        from platvib.apps.simulate.moving import MovingArm

        self.arm = MovingArm(Simulator(lin0), trajectory, feedforward)
        self.ref = self.arm.reference(times)
        self.knot_t, self.knot_c = knot_t, knot_c
        self.h = times[1] - times[0] if times.size > 1 else 1.0

    def damping(self, k: int) -> np.ndarray:
        """The damping matrix at sample k: interpolated between the segments' models."""
        t = k * self.h
        kt = self.knot_t
        if kt.size == 1 or t <= kt[0]:
            return self.knot_c[0]
        if t >= kt[-1]:
            return self.knot_c[-1]
        j = int(np.searchsorted(kt, t)) - 1
        w = (t - kt[j]) / (kt[j + 1] - kt[j])
        return (1.0 - w) * self.knot_c[j] + w * self.knot_c[j + 1]

    def accel_for(self, g_map, probe_map):
        arm, ref = self.arm, self.ref
        n = arm.n

        def accel(k, y, ug, f, p):
            force = g_map @ f + (probe_map @ p if p.size else 0.0)
            return arm.acceleration(y[: 2 * n], ug, ref, k, force, self.damping(k))

        return accel

    def tool(self, states, ug) -> np.ndarray:
        n = self.arm.n
        return np.array(
            [
                self.arm.tool(y[: 2 * n], g, self.ref, k)[2]
                for k, (y, g) in enumerate(zip(states, ug))
            ]
        )


def _zero_ground(t):
    t = np.asarray(t, dtype=float)
    return np.zeros(t.shape + (3,))


def simulate_moving_arm(
    spec,
    settings: ControlSettings,
    q_start,
    q_end,
    duration_s: float,
    *,
    knots: int = 12,
    seed: int = 0,
    linear: bool = False,
    motion_s: tuple[float, float] | None = None,
    feedforward: str = "inverse-dynamics",
    settle_s: float | None = None,
    probe: ProbeSettings | None = None,
) -> MovingArmSimulation:
    """A linear controller (fixed or scheduled) in the loop while the arm moves.

    Args:
        spec: The model.
        settings: Controller and schedule (designed at ``q_start``).
        q_start: First arm configuration [rad or m].
        q_end: Last arm configuration.
        duration_s: Record length [s].
        knots: Segments of the record (a plant and a controller each).
        seed: Seed of the floor and the sensor noise.
        linear: Frozen-time linear plant per segment (no nonlinear dynamics, no arm
            inertial forces).
        motion_s: ``(start, end)`` of the motion [s] (default: from the end of the settling
            time to the end of the record).
        feedforward: Joint servo feedforward, ``"inverse-dynamics"`` or ``"gravity"``.
        settle_s: Start discarded from the statistics [s] (default 2 s or 20 %).
        probe: The probe torque and observer tuning (schedule ``observer``).
    """
    if not controller_kind(settings.controller).linear:
        raise ArgumentError("the moving-arm record takes a linear controller", field="controller")
    if knots < 1:
        raise ArgumentError(f"need >= 1 knots, got {knots}", field="knots")
    settle = min(2.0, 0.2 * duration_s) if settle_s is None else float(settle_s)
    start, end = (settle, duration_s) if motion_s is None else motion_s
    run = _Run(spec, settings, q_start, q_end, duration_s, knots, seed, linear, probe)
    run.build((start, end), feedforward)
    obs, steps = run.obs, run.steps
    if obs:
        hist, tool = run.record(run.profile, True, obs.choose, obs.observe)
        run.ctrls = hist["controllers"]  # the still-floor run replays the observer's choices
    else:
        hist, tool = run.record(run.profile, True)
    if linear and not obs:  # no floor, no noise, no probe: the linear record is zero
        tool_still = np.zeros_like(tool)
    else:
        tool_still = run.record(_zero_ground, False)[1]
    hist["tool"] = tool - tool_still
    keep = run.times >= settle
    sim = _result(run.loops[0], hist, settle, None)
    predicted, per_knot = _prediction(run.loops, run.ctrls, run.bounds, keep)
    path = run.path
    rigid = path.arm.reference_tool(path.ref)[:, 2] if path else np.zeros(steps + 1)
    sim = dataclasses.replace(sim, predicted=predicted)
    report = None
    if obs:
        q_starts = run.trajectory(run.bounds[:-1] * run.h)[0]
        report = obs.report(spec, run.qs, run.mid_t, q_starts, tool_still - rigid, keep)
    return MovingArmSimulation(
        sim, run.mid_t, run.qs, per_knot, predicted, settings.schedule, tool, tool_still, rigid,
        linear, report,
    )  # fmt: skip


class _Run:
    """The segments, controllers, dynamics and floor of one moving-arm simulation."""

    def __init__(self, spec, settings, q_start, q_end, duration_s, knots, seed, linear, probe):
        from platvib.analysis.linear import linearize

        self.spec, self.settings, self.linear, self.seed = spec, settings, linear, seed
        self.q_start = np.asarray(spec.configuration(None, list(q_start)), dtype=float)
        self.q_end = np.asarray(spec.configuration(None, list(q_end)), dtype=float)
        self.lin0 = linearize(spec, self.q_start)
        self.core0 = ActivePlant.from_linear(self.lin0, settings.actuator)
        self.shaped0 = self.core0.shaped(settings.psd, settings.band_hz)
        fs = self.core0.actuator.sample_rate
        check_duration(duration_s, fs, MAX_MOVING_SAMPLES)
        check_sample_rate(fs, settings.band_hz)
        self.h = 1.0 / fs
        self.steps = int(round(duration_s * fs))
        self.bounds = np.linspace(0, self.steps, knots + 1).round().astype(int)
        self.mid_t = 0.5 * (self.bounds[:-1] + self.bounds[1:]) * self.h
        self.times = np.arange(self.steps + 1) * self.h
        self.profile = floor_profile(self.shaped0, duration_s + self.h, 4.0 * fs, seed=seed)
        self.duration_s, self.probe = duration_s, probe

    def build(self, motion_s, feedforward: str) -> None:
        """The trajectory, the controllers (or the observer), the segments' plants."""
        from platvib.analysis.linear import linearize
        from platvib.apps.simulate.moving import JointTrajectory

        spec, settings = self.spec, self.settings
        start, end = motion_s
        self.trajectory = JointTrajectory(
            tuple(self.q_start), tuple(self.q_end), max(end - start, 1e-9), start
        )
        self.qs = self.trajectory(self.mid_t)[0]
        adaptive = settings.schedule == "observer"
        design = dataclasses.replace(settings, schedule="none") if adaptive else settings
        configs = [("start", tuple(self.q_start))]
        controller_at, info = _controllers(spec, configs, design, self.core0, self.shaped0)
        self.obs = None
        fs = 1.0 / self.h
        if adaptive:
            fallback = controller_at(0, self.lin0)
            self.obs = _observer(
                spec, settings, self.q_start, info, fallback, self.probe, fs, self.duration_s
            )
        self.loops, self.ctrls = [], []
        for j, q in enumerate(self.qs):
            lin = linearize(spec, q)
            shaped = ActivePlant.from_linear(lin, settings.actuator).shaped(
                settings.psd, settings.band_hz
            )
            dofs = (lin.free_names.index(self.obs.joint),) if self.obs else ()
            self.loops.append(Loop(shaped, self.h, self.linear, probe_dofs=dofs))
            self.ctrls.append(None if self.obs else controller_at(j, lin))
        self.path = None
        if not self.linear:
            knot_c = [lp.core.lin.C for lp in self.loops]
            self.path = _Path(
                spec, self.lin0, self.trajectory, self.times, self.mid_t, knot_c, feedforward
            )

    def record(self, ground, noise: bool, choose=None, observe=None):
        """One run on ``ground``: the recorded arrays and the tool ee_z."""
        torque = self.obs.signal if self.obs else None
        bounds, steps = self.bounds, self.steps
        segs = [
            Segment(lp, c, int(bounds[j]), int(bounds[j + 1]), ground, probe=torque)
            for j, (lp, c) in enumerate(zip(self.loops, self.ctrls))
        ]
        accel = None
        if not self.linear:
            accel = self.path.accel_for(self.core0.G, self.loops[0].probe_map)
        rng = np.random.default_rng(self.seed + 1)
        hist = run_segments(
            segs, ground, steps, accel, rng, noise=noise, choose=choose, observe=observe
        )
        if self.linear:
            tool = np.concatenate(
                [_linear_tool(sg.loop, hist, sg.first, sg.last) for sg in segs]
                + [_linear_tool(segs[-1].loop, hist, steps, steps + 1)]
            )
        else:
            tool = self.path.tool(hist["states"], hist["ground_all"])
        return hist, tool


def _observer(spec, settings, q_start, info, fallback, probe, fs, duration_s):
    """The observer in the loop: the probed joint, its schedule, the probe torque."""
    from platvib.apps.control.adaptive import ObserverInLoop, observer_schedule, probe_signal
    from platvib.apps.control.schedule import joints_that_matter
    from platvib.apps.control.workspace import node_design

    probe = probe or ProbeSettings()
    joint = joints_that_matter(spec, q_start, count=1)[0]
    from platvib.analysis.linear import linearize

    lin0 = linearize(spec, q_start)
    i = lin0.free_names.index(joint)
    amp = probe.torque_rms or 5e-4 * float(lin0.K_spring[i, i])
    band = (probe.band_hz[0], min(probe.band_hz[1], fs / 4.0))
    length = max(duration_s, probe.calibration_s) + 1.0
    signal = probe_signal(amp, band, length, 4.0 * fs, seed=12345)
    make = node_design(spec, settings, info)
    sched, nodes = observer_schedule(spec, q_start, joint, make, signal, fs, probe)
    obs = ObserverInLoop(sched, fallback, joint, 1.0 / fs, probe.drift)
    obs.signal, obs.amplitude, obs.band, obs.nodes, obs.probe = signal, amp, band, nodes, probe
    return obs


def _linear_tool(loop: Loop, hist: dict, first: int, last: int) -> np.ndarray:
    rows, direct = loop.core.lin.output_map(["ee_z"])
    states = hist["states"][first:last, : loop.n]
    return states @ rows[0] + direct[0] * hist["ground_all"][first:last, 0]


def _prediction(loops, ctrls, bounds, keep):
    """Time average of the frozen-pose sampled-loop mean squares over the kept samples."""
    per_knot, figs, counts = [], [], []
    for j, (lp, c) in enumerate(zip(loops, ctrls)):
        fig = sampled_figures(lp.shaped, c)
        per_knot.append(fig.tool_rms_m if fig else None)
        figs.append(fig)
        counts.append(int(np.count_nonzero(keep[bounds[j] : bounds[j + 1]])))
    w = np.asarray(counts, dtype=float)
    if any(f is None for f in figs) or w.sum() == 0:
        return None, per_knot
    w = w / w.sum()
    avg = [
        float(np.sqrt(sum(wi * getattr(f, key) ** 2 for wi, f in zip(w, figs))))
        for key in ("tool_rms_m", "tool_acc_rms_m_s2", "force_rms_n", "stroke_rms_m")
    ]
    return Figures(*avg), per_knot
