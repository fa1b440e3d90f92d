"""Sinestream estimation of frequency responses from simulated sine responses."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from platvib.analysis.linear import LinearModel
from platvib.apps.simulate.dynamics import Simulator
from platvib.apps.simulate.inputs import TWO_PI, Sine, check_finite, check_positive
from platvib.apps.simulate.integrator import MAX_SINESTREAM_STEPS
from platvib.errors import ArgumentError, EstimationError, UnstableError

__all__ = [
    "SinestreamResult",
    "settling_time",
    "sinestream",
    "sinestream_steps",
    "solve_ivp_sinestream",
]


@dataclass(frozen=True, eq=False)
class SinestreamResult:
    """Frequency response estimated from simulated sine responses.

    Attributes:
        frequency_hz: Frequencies [Hz].
        response: First-harmonic response over input, shape ``(outputs, frequencies)``.
        harmonics: ``|Y_k| / |Y_1|`` for k = 2..(1 + harmonics), shape
            ``(outputs, frequencies, harmonics)``: the nonlinear distortion.
        outputs: Output names.
        input_name: Input name.
        units: Units per output.
        amplitude_m: Input amplitude [m].
        settling_periods: Settling periods used per frequency.
        step_s: Integration step per frequency [s].
        linear: True when the linear model was simulated.
        seconds: Wall-clock time of the estimation [s].
    """

    frequency_hz: np.ndarray
    response: np.ndarray
    harmonics: np.ndarray
    outputs: tuple[str, ...]
    input_name: str
    units: tuple[str, ...]
    amplitude_m: float
    settling_periods: np.ndarray
    step_s: np.ndarray
    linear: bool
    seconds: float

    def to_frf(self):
        """The estimate as a :class:`platvib.analysis.frf.FrequencyResponse` (for plots and CSV)."""
        from platvib.analysis.frf import FrequencyResponse

        return FrequencyResponse(
            frequency_hz=self.frequency_hz,
            response=self.response,
            outputs=self.outputs,
            input_name=self.input_name,
            units=self.units,
        )

    def compare(self, analytic, threshold: float = 0.01) -> dict:
        """Largest deviation from an analytic response where ``|H| > threshold * max|H|``.

        Args:
            analytic: :class:`platvib.analysis.frf.FrequencyResponse` on the same grid and outputs.
            threshold: Fraction of each output's peak below which points are not compared.

        Returns:
            ``{"max_rel_error", "max_phase_error_deg", "per_output": {name: {...}}}`` with the
            magnitude error ``||H_s| - |H_a|| / |H_a|`` and phase error ``|arg(H_s / H_a)|``;
            ``peak_hz_analytic`` is the analytic response's true peak (between grid points),
            ``peak_hz_simulated_grid`` the grid frequency where the simulated |H| is largest.
        """
        if not np.allclose(analytic.frequency_hz, self.frequency_hz):
            raise ArgumentError("the analytic response is on another grid", field="analytic")
        per = {}
        for i, name in enumerate(self.outputs):
            ha = analytic.response[analytic._index(name)]
            hs = self.response[i]
            mag = np.abs(ha)
            mask = mag > threshold * mag.max()
            rel = np.abs(np.abs(hs) - mag)[mask] / mag[mask]
            ph = np.degrees(np.abs(np.angle(hs[mask] / ha[mask])))
            # the analytic side's true maximum (from the model, not the grid's largest
            # sample); the simulation is known only at the grid: its peak is a grid sample
            pk_a = float(analytic.peak_info(name).frequency_hz)
            pk_s = float(self.frequency_hz[np.argmax(np.abs(hs))])
            per[name] = {
                "max_rel_error": float(rel.max()) if rel.size else 0.0,
                "max_phase_error_deg": float(ph.max()) if ph.size else 0.0,
                "compared": int(mask.sum()),
                "peak_hz_analytic": pk_a,
                "peak_hz_simulated_grid": pk_s,
                "max_harmonic_ratio": float(self.harmonics[i].max(initial=0.0)),
            }
        return {
            "max_rel_error": max(p["max_rel_error"] for p in per.values()),
            "max_phase_error_deg": max(p["max_phase_error_deg"] for p in per.values()),
            "per_output": per,
        }


def settling_time(sim: Simulator, tolerance: float) -> float:
    """Time for the slowest mode to decay to ``tolerance`` of its amplitude [s].

    Args:
        sim: The simulator.
        tolerance: Decay to reach, a fraction of the initial amplitude.

    Raises:
        UnstableError: a mode does not decay (undamped or unstable): no steady state.
    """
    if not sim.slowest_decay > 1e-9:
        raise UnstableError(
            f"a mode does not decay (slowest decay rate {sim.slowest_decay:.3g} 1/s): "
            "no steady state to estimate",
            field="model",
        )
    return math.log(1.0 / tolerance) / sim.slowest_decay


def sinestream_steps(
    frequency_hz: Sequence[float] | np.ndarray,
    settling_time_s: float,
    *,
    steps_per_period: int = 32,
    max_step_s: float = 2e-3,
    ramp_periods: float = 2.0,
    estimation_periods: int = 4,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The step plan of :func:`sinestream`, per frequency, before any simulation.

    Args:
        frequency_hz: Frequencies [Hz].
        settling_time_s: Settling time of the slowest mode [s] (:func:`settling_time`).
        steps_per_period: Steps per input period (at least).
        max_step_s: Largest step [s].
        ramp_periods: Periods of the amplitude ramp.
        estimation_periods: Periods of the DFT.

    Returns:
        ``(steps_per_period, settling_periods, steps)`` per frequency as floats (exact
        integers where they fit; the total ``steps.sum()`` is the work of the estimate:
        ``(ramp + settling + estimation periods) * steps per period``).
    """
    freq = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    with np.errstate(over="ignore", invalid="ignore"):
        per_period = steps_per_period * np.maximum(
            1.0, np.ceil((1.0 / freq) / (steps_per_period * max_step_s))
        )
        n_settle = np.maximum(1.0, np.ceil(settling_time_s * freq))
        steps = (ramp_periods + n_settle + estimation_periods) * per_period
    return per_period, n_settle, np.round(steps)


def _check_plan_args(
    freq, amplitude_m, max_step_s, ramp_periods, steps_per_period, estimation_periods, tolerance
) -> None:
    """Validate the arguments of :func:`sinestream` (see there)."""
    if freq.size == 0 or not np.all(np.isfinite(freq)) or np.any(freq <= 0):
        raise ArgumentError("frequencies must be finite and > 0", field="frequency_hz")
    check_positive("amplitude_m", amplitude_m)
    check_positive("max_step_s", max_step_s)
    check_finite("ramp_periods", ramp_periods)
    if ramp_periods < 0:
        raise ArgumentError(f"need >= 0, got {ramp_periods}", field="ramp_periods")
    if not isinstance(steps_per_period, (int, np.integer)) or steps_per_period < 8:
        raise ArgumentError(
            f"need an integer >= 8, got {steps_per_period!r}", field="steps_per_period"
        )
    if not isinstance(estimation_periods, (int, np.integer)) or estimation_periods < 1:
        raise ArgumentError(
            f"need an integer >= 1, got {estimation_periods!r}", field="estimation_periods"
        )
    if not 0 < tolerance < 1:
        raise ArgumentError(f"need 0 < tolerance < 1, got {tolerance}", field="settle_tolerance")


def _check_plan_size(sim, plan_steps: np.ndarray, outputs: int, max_total_steps: int) -> None:
    """Refuse a sinestream plan beyond ``max_total_steps`` or one run's memory."""
    total_steps = float(plan_steps.sum())
    if not total_steps <= max_total_steps:
        raise ArgumentError(
            f"{total_steps:.3g} integration steps over {plan_steps.size} frequencies exceed "
            f"{max_total_steps:.3g}: fewer or lower frequencies or a larger settle_tolerance",
            field="frequency_hz",
        )
    cap = sim.max_steps(outputs)
    if not float(plan_steps.max()) <= cap:
        raise ArgumentError(
            f"{float(plan_steps.max()):.3g} steps at one frequency exceed one run's "
            f"{cap:.3g}: a larger max_step_s or settle_tolerance",
            field="frequency_hz",
        )


def sinestream(
    lin: LinearModel,
    frequency_hz: Sequence[float] | np.ndarray,
    *,
    outputs: Sequence[str] | str = ("ee_z",),
    amplitude_m: float = 1e-5,
    linear: bool = False,
    steps_per_period: int = 32,
    max_step_s: float = 2e-3,
    ramp_periods: float = 2.0,
    estimation_periods: int = 4,
    settle_tolerance: float = 1e-3,
    harmonics: int = 3,
    order: int = 4,
    simulator: Simulator | None = None,
    max_total_steps: int = MAX_SINESTREAM_STEPS,
    progress: Callable[[int, int, float], None] | None = None,
) -> SinestreamResult:
    """Estimate the frequency response by simulated sine responses, one frequency at a time.

    Long because of its documented argument list: the work is in the helpers.

    Args:
        lin: The linear model at the configuration (the nonlinear model is built around it).
        frequency_hz: Frequencies [Hz].
        outputs: Output names.
        amplitude_m: Input displacement amplitude [m].
        linear: Simulate the linear model (exact discretisation) instead of the nonlinear one.
        steps_per_period: Steps per period of the input (at least; more below
            ``1 / (steps_per_period * max_step_s)``).
        max_step_s: Largest step [s].
        ramp_periods: Periods of the smooth amplitude ramp.
        estimation_periods: Whole periods of the DFT.
        settle_tolerance: Decay of the slowest mode required before estimating.
        harmonics: Number of higher harmonics to report (2nd, 3rd, ...).
        order: Order of the exponential Adams-Bashforth scheme for the nonlinear remainder.
        simulator: A :class:`Simulator` of ``lin`` to reuse.
        max_total_steps: Refuse (before simulating) a plan of more integration steps over
            all frequencies (:func:`sinestream_steps`).
        progress: Called after each frequency with ``(done, total, frequency_hz)``.

    Returns:
        The estimate with harmonics.

    Raises:
        ArgumentError: a parameter out of range, or a plan beyond ``max_total_steps`` or
            beyond the memory of one run (:meth:`Simulator.max_steps`).
    """
    started = time.perf_counter()
    names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    freq = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    _check_plan_args(
        freq,
        amplitude_m,
        max_step_s,
        ramp_periods,
        steps_per_period,
        estimation_periods,
        settle_tolerance,
    )
    sim = simulator if simulator is not None else Simulator(lin)
    lin.output_map(names)  # unknown names raise OutputError before any simulation
    t_settle = settling_time(sim, settle_tolerance)
    plan_pp, plan_settle, plan_steps = sinestream_steps(
        freq,
        t_settle,
        steps_per_period=steps_per_period,
        max_step_s=max_step_s,
        ramp_periods=ramp_periods,
        estimation_periods=estimation_periods,
    )
    _check_plan_size(sim, plan_steps, len(names), max_total_steps)
    resp = np.zeros((len(names), freq.size), dtype=complex)
    harm = np.zeros((len(names), freq.size, harmonics))
    settle_periods = np.zeros(freq.size, dtype=int)
    steps_used = np.zeros(freq.size)
    for j, f_hz in enumerate(freq):
        period = 1.0 / f_hz
        per_period = int(plan_pp[j])
        h = period / per_period
        excitation = Sine(amplitude_m, f_hz, ramp_s=ramp_periods * period)
        steps = int(plan_steps[j])
        first = steps - estimation_periods * per_period
        result = sim.run(
            excitation, steps * h, h, outputs=names, linear=linear, order=order, record_from=first
        )
        resp[:, j], harm[:, j] = _harmonics(result, names, f_hz, first, steps, harmonics)
        settle_periods[j] = int(plan_settle[j])
        steps_used[j] = h
        if progress is not None:
            progress(j + 1, freq.size, float(f_hz))
    return SinestreamResult(
        frequency_hz=freq,
        response=resp,
        harmonics=harm,
        outputs=names,
        input_name=lin.input_name,
        units=tuple(lin.output_units(n) for n in names),
        amplitude_m=float(amplitude_m),
        settling_periods=settle_periods,
        step_s=steps_used,
        linear=linear,
        seconds=time.perf_counter() - started,
    )


def _harmonics(result, names, f_hz: float, first: int, steps: int, harmonics: int):
    """First-harmonic responses and the higher harmonics' ratios over samples first..steps."""
    t = result.time_s[first:steps]
    basis = np.exp(-1j * TWO_PI * f_hz * np.outer(np.arange(1, harmonics + 2), t))
    x1 = 2.0 / t.size * (basis[0] @ result.input[first:steps, 0])
    if abs(x1) == 0:
        raise EstimationError("zero input over the estimation window", field="amplitude_m")
    resp = np.zeros(len(names), dtype=complex)
    harm = np.zeros((len(names), harmonics))
    for i, name in enumerate(names):
        coeffs = 2.0 / t.size * (basis @ result.outputs[name][first:steps])
        resp[i] = coeffs[0] / x1
        harm[i] = np.abs(coeffs[1:]) / max(abs(coeffs[0]), 1e-300)
    return resp, harm


def solve_ivp_sinestream(
    lin: LinearModel,
    frequency_hz: Sequence[float] | np.ndarray,
    *,
    outputs: Sequence[str] = ("ee_z",),
    amplitude_m: float = 1e-5,
    ramp_periods: float = 2.0,
    estimation_periods: int = 4,
    settle_tolerance: float = 1e-3,
    samples_per_period: int = 32,
    method: str = "RK45",
    rtol: float = 1e-8,
    atol: float = 1e-14,
) -> np.ndarray:
    """The plain alternative: a sinestream of the linear model with ``scipy.integrate.solve_ivp``.

    Same ramp, settling and DFT as :func:`sinestream`; for the benchmark and as a
    cross-library check. Returns the first-harmonic response, shape ``(outputs, freqs)``.

    Args:
        lin: The linear model at the configuration.
        frequency_hz: Frequencies [Hz].
        outputs: Output names.
        amplitude_m: Input displacement amplitude [m].
        ramp_periods: Periods of the smooth amplitude ramp.
        estimation_periods: Whole periods of the DFT.
        settle_tolerance: Decay of the slowest mode required before estimating.
        samples_per_period: Output samples per period of the DFT.
        method: solve_ivp method (RK45, Radau, BDF, LSODA ...).
        rtol: Relative tolerance of solve_ivp.
        atol: Absolute tolerance of solve_ivp.
    """
    from scipy.integrate import solve_ivp

    sim = Simulator(lin)
    a, b = sim.A, sim.B
    rows, direct = lin.output_map(list(outputs))
    n = lin.n
    t_settle = settling_time(sim, settle_tolerance)
    freq = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    resp = np.zeros((len(outputs), freq.size), dtype=complex)
    for j, f_hz in enumerate(freq):
        period = 1.0 / f_hz
        n_settle = max(1, math.ceil(t_settle * f_hz))
        excitation = Sine(amplitude_m, f_hz, ramp_s=ramp_periods * period)
        start = (ramp_periods + n_settle) * period
        t_eval = start + np.arange(estimation_periods * samples_per_period) * (
            period / samples_per_period
        )

        def rhs(t, z, excitation=excitation):
            return a @ z + b @ excitation(t)

        options = {"jac": a} if method in ("Radau", "BDF", "LSODA") else {}
        sol = solve_ivp(
            rhs,
            (0.0, t_eval[-1]),
            np.zeros(2 * n),
            method=method,
            t_eval=t_eval,
            rtol=rtol,
            atol=atol,
            **options,
        )
        x = excitation(sol.t)[:, 0]
        basis = np.exp(-1j * TWO_PI * f_hz * sol.t)
        x1 = basis @ x
        y = rows @ sol.y[:n] + direct[:, None] * x[None]
        resp[:, j] = (y @ basis) / x1
    return resp
