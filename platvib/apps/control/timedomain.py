"""Proof in the time domain: the nonlinear simulator with the controller in the loop.

The plant is :class:`platvib.apps.simulate.Simulator` (Pinocchio's rigid-body dynamics
about the configuration) with the actuator force ``G f`` added to its generalised forces.
The actuator's first-order lag is integrated exactly with the mechanics (one matrix
exponential of ``[[A, B_f], [0, -omega_a]]``); the nonlinear remainder is carried by the
exponential Adams-Bashforth scheme of the simulator (order 4). The controller runs at the
actuator's ``sample_rate``: every sample it reads the sensors (their linear maps on the
state, plus white noise of variance ``sigma^2 fs / 2`` for the one-sided density sigma),
updates its state (the continuous design discretised by Tustin's rule), and holds its
command (zero-order hold), clipped at ``force_limit``.

The ground is a sample path of the floor the linear figures use: white ground velocity
through the band filter ``W(s)/s`` (:func:`platvib.apps.control.plant.floor_filter`),
discretised exactly (Van Loan) at four times the sample rate and interpolated by a C2
spline, so that the time-domain RMS and the Lyapunov prediction describe one process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from platvib.apps.control.designs import ClippedSkyhook
from platvib.apps.control.evaluate import Figures
from platvib.apps.control.loop import Controller
from platvib.apps.control.plant import ShapedPlant, floor_filter
from platvib.apps.control.runner import (
    Loop,
    Segment,
    check_sample_rate,
    discrete_matrices,
    run_segments,
    sampled_plant,
)
from platvib.errors import ArgumentError

__all__ = [
    "ClosedLoopSimulation",
    "SampledLoop",
    "floor_profile",
    "sampled_figures",
    "sampled_loop",
    "simulate_closed_loop",
]

#: Most samples of one closed-loop simulation at a fixed pose (10 min at 1 kHz): the record
#: keeps about 0.4 kB a sample (states, forces, strokes, the tool; 2 actuator states, 8
#: DOFs), some 0.25 GB at the cap.
MAX_SAMPLES = 600_000


def check_duration(duration_s, sample_rate: float, max_samples: int = MAX_SAMPLES) -> None:
    """Refuse a simulated duration that is not a finite positive number of samples within
    ``max_samples``.

    Args:
        duration_s: Simulated time [s].
        sample_rate: Sample rate [Hz].
        max_samples: The cap (memory, see :data:`MAX_SAMPLES`).

    Raises:
        ArgumentError: NaN, inf, non-positive or too long.
    """
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s)):
        raise ArgumentError(f"needs a finite duration [s], got {duration_s!r}", field="duration_s")
    steps = duration_s * sample_rate
    if not 1 <= round(steps) <= max_samples:
        raise ArgumentError(
            f"need 1 to {max_samples} samples at {sample_rate:g} Hz (at most "
            f"{max_samples / sample_rate:.4g} s), got {duration_s:g} s",
            field="duration_s",
        )


def floor_profile(shaped: ShapedPlant, duration_s: float, rate_hz: float, seed: int = 0):
    """A sample path of the shaped floor as a :class:`platvib.apps.simulate.Profile`.

    Args:
        shaped: The plant on the floor (its band and velocity PSD).
        duration_s: Length [s].
        rate_hz: Sample rate of the path [Hz] (interpolated by a C2 spline between).
        seed: Seed of the white noise.
    """
    from scipy.linalg import solve_continuous_lyapunov

    from platvib.apps.control.runner import psd_factor, van_loan
    from platvib.apps.simulate import Profile

    ag, bg, eg = floor_filter(shaped.band_hz)
    h = 1.0 / rate_hz
    steps = int(math.ceil(duration_s * rate_hz)) + 4
    k = ag.shape[0]
    q = shaped.velocity_psd / 2.0  # two-sided intensity of the ground velocity
    phi, qd = van_loan(ag, q * bg @ bg.T, h)
    chol = psd_factor(qd)
    rng = np.random.default_rng(seed)
    # start from the stationary distribution: no transient of the floor itself
    p_stat = solve_continuous_lyapunov(ag, -q * bg @ bg.T)
    g = psd_factor(p_stat) @ rng.standard_normal(k)
    x = np.empty(steps)
    noise = rng.standard_normal((steps, k)) @ chol.T
    for i in range(steps):
        x[i] = eg[0] @ g
        g = phi @ g + noise[i]
    return Profile(np.arange(steps) * h, x)


@dataclass(frozen=True, eq=False)
class ClosedLoopSimulation:
    """A closed-loop time history and its RMS figures.

    Attributes:
        time_s: Sample times [s].
        ground_m: Ground displacement [m].
        tool_m: Tool ee_z displacement from equilibrium [m] (forward kinematics).
        force_n: Actuator force per actuator [N], ``(samples, m)``.
        stroke_m: Isolator deflection per mount [m].
        command_n: Commanded force per actuator [N] (after the saturation).
        saturated_fraction: Share of samples with a command at the force limit.
        figures: RMS over the record after ``settle_s`` (the tool from its mean).
        predicted: The Lyapunov prediction of the same figures (linear, continuous loop).
        linear: True when the linear model was simulated.
        settle_s: Discarded start [s].
        warnings: Saturation and stroke messages.
        states: Core plant states ``(q, q', f)`` per sample.
        ground_state: Ground ``(x, x', x'')`` per sample.
    """

    time_s: np.ndarray
    ground_m: np.ndarray
    tool_m: np.ndarray
    force_n: np.ndarray
    stroke_m: np.ndarray
    command_n: np.ndarray
    saturated_fraction: float
    figures: Figures
    predicted: Figures | None
    linear: bool
    settle_s: float
    warnings: tuple[str, ...] = field(default=())
    states: np.ndarray | None = field(default=None, repr=False)
    ground_state: np.ndarray | None = field(default=None, repr=False)

    def signal(self, plant, name: str) -> np.ndarray:
        """A plant signal (:meth:`ActivePlant.signal`) along the record, linear in the state.

        Args:
            plant: The plant (:class:`~platvib.apps.control.plant.ActivePlant`).
            name: Name of the value (for messages) or of the signal.
        """
        c, d, e = plant.signal(name)
        return self.states @ c + self.command_n @ d + self.ground_state @ e

    def to_dict(self) -> dict:
        """JSON-ready summary (no arrays)."""
        return {
            "duration_s": float(self.time_s[-1]),
            "samples": int(self.time_s.size),
            "simulation": "linear" if self.linear else "nonlinear",
            "settle_s": self.settle_s,
            "figures": self.figures.to_dict(),
            "predicted": self.predicted.to_dict() if self.predicted else None,
            "saturated_fraction": self.saturated_fraction,
            "warnings": list(self.warnings),
        }


def simulate_closed_loop(
    shaped: ShapedPlant,
    ctrl: Controller | ClippedSkyhook,
    duration_s: float,
    *,
    seed: int = 0,
    linear: bool = False,
    settle_s: float | None = None,
    predicted: Figures | None = None,
    ground=None,
) -> ClosedLoopSimulation:
    """Simulate the closed loop on a sample path of the floor.

    Args:
        shaped: The plant on the floor (configuration, actuator, sensors, floor).
        ctrl: A linear controller, or the semi-active :class:`ClippedSkyhook` law.
        duration_s: Simulated time [s].
        seed: Seed of the floor and the sensor noise.
        linear: Simulate the linear model (no nonlinear remainder).
        settle_s: Start discarded from the statistics [s] (default: 2 s or 20 % of the record).
        predicted: The linear prediction to report beside (e.g. :func:`figures`).
        ground: A ground input ``t -> (x, x', x'')`` (e.g. :class:`platvib.apps.simulate.Sine`)
            instead of a sample path of the floor.

    Returns:
        The time history, its RMS figures and warnings (saturation, stroke).
    """
    core = shaped.core
    act = core.actuator
    fs = act.sample_rate
    h = 1.0 / fs
    check_duration(duration_s, fs)
    steps = int(round(duration_s * fs))
    if ground is None:
        check_sample_rate(fs, shaped.band_hz)
    settle = min(2.0, 0.2 * duration_s) if settle_s is None else float(settle_s)
    loop = Loop(shaped, h, linear)
    profile = (
        floor_profile(shaped, duration_s + h, 4.0 * fs, seed=seed) if ground is None else ground
    )
    accel, tool = _fixed_pose(loop, linear)
    segment = Segment(loop, ctrl, 0, steps, profile)
    hist = run_segments([segment], profile, steps, accel, np.random.default_rng(seed + 1))
    hist["tool"] = _tool_history(loop, hist["states"], hist["ground_all"], tool)
    return _result(loop, hist, settle, predicted)


def _fixed_pose(loop: Loop, linear: bool):
    """``(accel, tool)`` of the nonlinear dynamics at the configuration (None when linear)."""
    if linear:
        return None, None
    from platvib.apps.simulate import Simulator

    core, n = loop.core, loop.n
    sim = Simulator(core.lin)

    def accel(k, y, ug, f, p):
        return sim.acceleration(y[: 2 * n], ug, core.G @ f)

    def tool(k, y, ug):
        return sim.tool_displacement(y[: 2 * n], ug)[2]

    return accel, tool


def _tool_history(loop: Loop, states: np.ndarray, ug: np.ndarray, tool=None, first: int = 0):
    """Tool ee_z displacement along a record: ``tool(k, y, ground)`` (forward kinematics of
    the nonlinear model) or, when None, the linear output map.

    Args:
        loop: The plant (its linear model's output map).
        states: Plant states, one row per sample.
        ug: Ground ``(x, x', x'')`` per sample.
        tool: Nonlinear tool function or None.
        first: Sample index of the first row.
    """
    n = loop.n
    if tool is None:
        rows, direct = loop.core.lin.output_map(["ee_z"])
        return states[:, :n] @ rows[0] + direct[0] * ug[:, 0]
    return np.array([tool(first + i, y, g) for i, (y, g) in enumerate(zip(states, ug))])


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean((x - x.mean(axis=0)) ** 2)))


def _result(loop: Loop, hist: dict, settle: float, predicted) -> ClosedLoopSimulation:
    t = hist["time"]
    keep = t >= settle
    tool = hist["tool"][keep]
    acc = np.gradient(np.gradient(hist["tool"], loop.h), loop.h)[keep]
    figs = Figures(
        _rms(tool),
        _rms(acc),
        max(_rms(hist["force"][keep, j]) for j in range(loop.m)),
        max(_rms(hist["stroke"][keep, j]) for j in range(loop.m)),
    )
    warnings = []
    act = loop.core.actuator
    if hist["saturated"] > 0:
        warnings.append(
            f"the actuator saturated at {act.force_limit:g} N in {100 * hist['saturated']:.3g} % "
            "of the samples: the linear prediction does not hold"
        )
    peak_stroke = float(np.abs(hist["stroke"]).max())
    if peak_stroke > act.stroke_limit:
        warnings.append(
            f"the isolator deflection reached {peak_stroke:.4g} m, beyond the stroke limit "
            f"{act.stroke_limit:g} m (end stops are not modelled)"
        )
    return ClosedLoopSimulation(
        time_s=t,
        ground_m=hist["ground"],
        tool_m=hist["tool"],
        force_n=hist["force"],
        stroke_m=hist["stroke"],
        command_n=hist["command"],
        saturated_fraction=float(hist["saturated"]),
        figures=figs,
        predicted=predicted,
        linear=loop.linear,
        settle_s=settle,
        warnings=tuple(warnings),
        states=hist["states"],
        ground_state=hist["ground_all"],
    )


@dataclass(frozen=True, eq=False)
class SampledLoop:
    """Second moments of the sampled-data loop at the samples (:func:`sampled_loop`).

    Attributes:
        shaped: The plant on the floor.
        cov: Covariance of ``S = (Z, xc, u_prev)``.
        ku: The command on ``S`` (``u = ku S + dd v``).
        dd: The command on the sensor noise.
        v: Covariance of the discrete sensor noise.
    """

    shaped: ShapedPlant
    cov: np.ndarray
    ku: np.ndarray
    dd: np.ndarray
    v: np.ndarray

    def rms(self, name: str) -> float:
        """RMS of a plant signal at the samples.

        Args:
            name: Signal name (:meth:`ActivePlant.signal`).
        """
        c, d = self.shaped.signals([name])
        row = np.hstack([c[0], np.zeros(self.cov.shape[0] - c.shape[1])]) + d[0] @ self.ku
        extra = d[0] @ self.dd @ self.v @ self.dd.T @ d[0] if self.v.size else 0.0
        return float(np.sqrt(max(row @ self.cov @ row + extra, 0.0)))

    def command_covariance(self) -> np.ndarray:
        """Covariance of the command ``u`` at the samples [N^2]."""
        extra = self.dd @ self.v @ self.dd.T if self.v.size else 0.0
        return self.ku @ self.cov @ self.ku.T + extra

    def figures(self) -> Figures:
        """The four RMS figures."""
        m = self.shaped.core.m
        return Figures(
            self.rms("tool"),
            self.rms("tool_acc"),
            max(self.rms(f"force:{j}") for j in range(m)),
            max(self.rms(f"stroke:{j}") for j in range(m)),
        )


def sampled_loop(shaped: ShapedPlant, ctrl) -> SampledLoop | None:
    """The sampled-data loop that :func:`simulate_closed_loop` runs, linear, at the samples.

    The plant discretised exactly (zero-order hold of the command, the white ground
    velocity by Van Loan), the controller by Tustin's rule at the sample rate (or its own
    discrete matrices), the sensors read with the command of the previous sample and
    discrete noise of variance ``sigma^2 fs / 2``: the state ``S = (Z, xc, u_prev)`` obeys
    ``S+ = F S + G (w, v)``, and its covariance comes from the discrete Lyapunov equation.
    No saturation.

    Args:
        shaped: The plant on the floor (:meth:`ActivePlant.shaped`).
        ctrl: The controller.

    Returns:
        The loop's moments, or None when it is unstable.
    """
    from scipy.linalg import solve_discrete_lyapunov

    core = shaped.core
    fs = core.actuator.sample_rate
    h = 1.0 / fs
    nz, m = shaped.A.shape[0], core.m
    phi, gam, qd = sampled_plant(shaped, h)
    ad, bd, cd, dd = discrete_matrices(ctrl, h)
    k = ad.shape[0]
    p = len(ctrl.inputs)
    cy, dy = shaped.signals(list(ctrl.inputs)) if p else (np.zeros((0, nz)), np.zeros((0, m)))
    # u = ku S + dd v with S = (Z, xc, u_prev)
    ku = np.hstack([dd @ cy, cd, dd @ dy])
    ns = nz + k + m
    f = np.zeros((ns, ns))
    f[:nz, :nz] = phi
    f[:nz] += gam @ ku
    f[nz : nz + k] = bd @ np.hstack([cy, np.zeros((p, k)), dy])
    f[nz : nz + k, nz : nz + k] += ad
    f[nz + k :] = ku
    if not np.all(np.abs(np.linalg.eigvals(f)) < 1.0):
        return None
    v = np.diag(np.asarray(ctrl.noise, dtype=float) ** 2 * fs / 2.0)
    g_v = np.vstack([gam @ dd, bd, dd])
    q = np.zeros((ns, ns))
    q[:nz, :nz] = qd
    q += g_v @ v @ g_v.T
    cov = solve_discrete_lyapunov(f, 0.5 * (q + q.T))
    return SampledLoop(shaped, cov, ku, dd, v)


def sampled_figures(shaped: ShapedPlant, ctrl) -> Figures | None:
    """The linear prediction of the sampled-data loop that :func:`simulate_closed_loop` runs
    (:func:`sampled_loop`).

    Args:
        shaped: The plant on the floor (:meth:`ActivePlant.shaped`).
        ctrl: The controller.

    Returns:
        The figures, or None when the sampled loop is unstable.
    """
    loop = sampled_loop(shaped, ctrl)
    return None if loop is None else loop.figures()
