"""The closed loop while the arm moves: a frozen-time linear plant along a joint trajectory.

The arm goes from ``q_start`` to ``q_end`` along a smooth (C2) path over the record. The
record is cut into ``knots`` segments; in each the plant is the linear model at the
configuration of the segment's midpoint and the controller is the fixed design (schedule
``none``), the grid-scheduled one at that configuration (``grid``) or the one the
observer's frequency estimate selects (``observer``): the scheduled controller follows
``q(t)``. The vibration state and the controller state carry over from segment to segment.

This is a linear time-varying (frozen-time) model of the vibration about the moving
equilibrium: the inertial forces of the arm's own motion and the change of the static
equilibrium are not in it (the nonlinear simulator of :mod:`platvib.apps.simulate` is
built about one configuration).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from platvib.apps.control.plant import ActivePlant
from platvib.apps.control.timedomain import (
    ClosedLoopSimulation,
    _Loop,
    _result,
    _run,
    _Segment,
    floor_profile,
    sampled_figures,
)
from platvib.apps.control.workspace import ControlSettings, _controllers
from platvib.errors import ArgumentError

__all__ = ["MovingArmSimulation", "simulate_moving_arm"]


@dataclass(frozen=True, eq=False)
class MovingArmSimulation:
    """A closed-loop record while the arm moves.

    Attributes:
        simulation: The record (time, tool, force, stroke, RMS figures).
        knot_time_s: Midpoint time of each segment [s].
        knot_q: Arm configuration of each segment, one row each.
        predicted_tool_rms_m: Sampled-loop tool RMS at each segment's configuration, frozen
            [m] (None where that loop is unstable).
        schedule: The schedule the controller followed.
    """

    simulation: ClosedLoopSimulation
    knot_time_s: np.ndarray
    knot_q: np.ndarray
    predicted_tool_rms_m: list
    schedule: str


def _path(q_start, q_end, t: np.ndarray, duration_s: float) -> np.ndarray:
    s = np.clip(t / duration_s, 0.0, 1.0)
    r = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
    return np.asarray(q_start)[None, :] + r[:, None] * (np.asarray(q_end) - q_start)[None, :]


def simulate_moving_arm(
    spec,
    settings: ControlSettings,
    q_start,
    q_end,
    duration_s: float,
    *,
    knots: int = 12,
    seed: int = 0,
) -> MovingArmSimulation:
    """The LQG (fixed or scheduled) in the loop while the arm moves from q_start to q_end.

    Args:
        spec: The model.
        settings: Controller and schedule (designed at ``q_start``).
        q_start: First arm configuration [rad or m].
        q_end: Last arm configuration.
        duration_s: Record length [s] (the motion spans it).
        knots: Segments of frozen plant.
        seed: Seed of the floor and the sensor noise.
    """
    from platvib.analysis.linear import linearize

    if settings.controller == "semi-active":
        raise ArgumentError("the moving-arm record takes a linear controller", field="controller")
    if knots < 1:
        raise ArgumentError(f"need >= 1 knots, got {knots}", field="knots")
    q_start = np.asarray(spec.configuration(None, list(q_start)), dtype=float)
    q_end = np.asarray(spec.configuration(None, list(q_end)), dtype=float)
    lin0 = linearize(spec, q_start)
    core0 = ActivePlant.from_linear(lin0, settings.actuator)
    shaped0 = core0.shaped(settings.psd, settings.band_hz)
    controller_at, _ = _controllers(spec, [("start", tuple(q_start))], settings, core0, shaped0)
    fs = core0.actuator.sample_rate
    steps = int(round(duration_s * fs))
    bounds = np.linspace(0, steps, knots + 1).round().astype(int)
    mid_t = 0.5 * (bounds[:-1] + bounds[1:]) / fs
    qs = _path(q_start, q_end, mid_t, duration_s)
    profile = floor_profile(shaped0, duration_s + 1.0 / fs, 4.0 * fs, seed=seed)
    rng = np.random.default_rng(seed + 1)
    segments, predicted = [], []
    for j, q in enumerate(qs):
        lin = linearize(spec, q)
        shaped = ActivePlant.from_linear(lin, settings.actuator).shaped(
            settings.psd, settings.band_hz
        )
        ctrl = controller_at(j, lin)
        loop = _Loop(shaped, 1.0 / fs, linear=True)
        segments.append(_Segment(loop, ctrl, int(bounds[j]), int(bounds[j + 1]), profile, rng))
        fig = sampled_figures(shaped, ctrl)
        predicted.append(fig.tool_rms_m if fig else None)
    hist = _run(segments, profile, steps)
    sim = _result(segments[0].loop, hist, min(2.0, 0.2 * duration_s), None)
    return MovingArmSimulation(sim, mid_t, qs, predicted, settings.schedule)
