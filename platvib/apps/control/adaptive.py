"""The observer schedule in the time domain: the stiffness observer (the EKF of
:mod:`platvib.apps.estimation`) runs in the loop on simulated measured signals.

The observer needs a known force: a small band-limited random probe torque is added at
the joint that moves the dominant frequency most (:func:`~.schedule.joints_that_matter`),
and the observer (:class:`~platvib.apps.estimation.StiffnessObserver`, fed every sample)
reads that torque and the joint's encoder (its noise included, the deflection from the
joint's reference) while the floor shakes the platform: the floor's share of the joint
motion is an unmeasured force to it. A 1-DOF observer on a coupled joint converges to the
best 1-DOF fit of the joint's response over the probe's band
(:func:`~platvib.apps.estimation.one_dof_fit`), not to a mode of the model, so the designs
of the schedule are indexed by that fit: at every design node the same probe drives the
noise-free linear model (:func:`~platvib.apps.estimation.joint_response`) and the fit's
natural frequency is the node's index. When a segment of the record starts, the
controller is interpolated at the observer's current estimate (the design point's
controller until the observer has warmed up or while it flags a problem).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.apps.control.schedule import FrequencySchedule
from platvib.errors import ArgumentError

__all__ = ["ObserverInLoop", "ProbeSettings", "observer_schedule", "probe_signal"]


@dataclass(frozen=True)
class ProbeSettings:
    """The probe torque and the observer's tuning.

    Attributes:
        torque_rms: RMS probe torque [N m] (default: 5e-4 of the joint's spring stiffness
            times 1 rad).
        band_hz: ``(f_lo, f_hi)`` of the probe [Hz] (default 3-80 Hz, capped at a quarter
            of the sample rate).
        drift: The observer's random-walk intensity of its parameters [1/sqrt(s)] (how
            fast it may follow a change).
        calibration_s: Length of the noise-free calibration record at each node [s].
    """

    torque_rms: float | None = None
    band_hz: tuple[float, float] = (3.0, 80.0)
    drift: float = 0.05
    calibration_s: float = 3.0

    def __post_init__(self) -> None:
        if self.torque_rms is not None and not (
            math.isfinite(self.torque_rms) and self.torque_rms > 0
        ):
            raise ArgumentError(f"must be > 0 [N m], got {self.torque_rms!r}", field="torque_rms")
        lo, hi = self.band_hz
        if not 0 < lo < hi:
            raise ArgumentError(f"need 0 < f_lo < f_hi, got {self.band_hz}", field="band_hz")


def probe_signal(amplitude: float, band_hz, duration_s: float, rate_hz: float, seed: int):
    """Band-limited Gaussian torque ``t -> (len(t), 1)`` [N m] (C2 spline of filtered noise).

    Args:
        amplitude: RMS torque [N m].
        band_hz: Band [Hz] (4th-order Butterworth band-pass).
        duration_s: Length [s].
        rate_hz: Rate of the underlying samples [Hz].
        seed: Seed of the noise.
    """
    from scipy.signal import butter, sosfilt

    from platvib.apps.simulate import Profile

    count = int(math.ceil(duration_s * rate_hz)) + 8
    hi = min(band_hz[1], 0.45 * rate_hz)
    sos = butter(2, [band_hz[0], hi], btype="band", fs=rate_hz, output="sos")
    raw = np.random.default_rng(seed).standard_normal(count + 2000)
    x = sosfilt(sos, raw)[2000:]  # the filter's start-up discarded
    x *= amplitude / float(np.std(x))
    taper = np.clip(np.arange(count) / (0.1 * rate_hz), 0.0, 1.0)  # 0.1 s fade-in
    prof = Profile(np.arange(count) / rate_hz, x * taper**3)

    def probe(t):
        return prof(np.asarray(t, dtype=float))[..., :1]

    return probe


def _calibrated_frequency(lin, joint: str, t: np.ndarray, torque: np.ndarray) -> float:
    """The natural frequency of the best 1-DOF fit of the joint's noise-free response."""
    from platvib.apps.estimation import joint_response, one_dof_fit

    i = lin.free_names.index(joint)
    y = joint_response(lin, joint, t, torque)
    start = (float(lin.K[i, i]), float(lin.C[i, i]), float(lin.M[i, i]))
    return float(one_dof_fit(t, torque, y, start)["natural_frequency_hz"])


def observer_schedule(spec, q0, joint: str, make, probe, rate_hz: float, settings, points=9):
    """Designs along ``joint`` indexed by what the observer converges to at each node.

    Args:
        spec: The model.
        q0: The design configuration (the other joints' values).
        joint: The probed and scheduled joint.
        make: ``q -> Controller`` (the design at a configuration).
        probe: The probe torque ``t -> (len(t), 1)``.
        rate_hz: The observer's sample rate [Hz].
        settings: :class:`ProbeSettings`.
        points: Design nodes over the joint's range.

    Returns:
        ``(FrequencySchedule, node values of the joint, their calibrated frequencies)``.
    """
    from platvib.analysis.linear import linearize

    t = np.arange(int(settings.calibration_s * rate_hz)) / rate_hz
    torque = probe(t)[:, 0]
    i = spec.joint_names.index(joint)
    designs, values = {}, []
    for v in np.linspace(*spec.joint_range(joint), points):
        q = list(q0)
        q[i] = float(v)
        f_hz = round(_calibrated_frequency(linearize(spec, q), joint, t, torque), 9)
        values.append((float(v), f_hz))
        designs.setdefault(f_hz, make(q))
    freqs = np.array(sorted(designs))
    if freqs.size < 2:
        raise ArgumentError(f"the observed frequency does not move along {joint}", field="schedule")
    return FrequencySchedule(freqs, tuple(designs[f] for f in freqs)), values


class ObserverInLoop:
    """The stiffness observer fed every sample, choosing the controller of each segment.

    Args:
        schedule: Designs indexed by the observer-equivalent frequency.
        fallback: The design point's controller (before the observer is ready).
        joint: The probed joint.
        dt: Sample interval [s].
        drift: The observer's parameter random walk [1/sqrt(s)].
    """

    def __init__(self, schedule: FrequencySchedule, fallback, joint: str, dt: float, drift):
        from platvib.apps.estimation import StiffnessObserver

        self.schedule, self.fallback, self.joint, self.dt = schedule, fallback, joint, dt
        self.observer = StiffnessObserver(drift=drift)
        self.index = list(fallback.inputs).index(f"joint:{joint}")
        self.estimate_hz = math.nan
        self.problem: str | None = None
        self.history: list[tuple[float, float]] = []  # (time, estimate) per segment start
        self._k = 0

    def observe(self, k: int, meas: np.ndarray, probe: np.ndarray) -> None:
        """Feed one sample: the probe torque and the joint's encoder reading.

        Args:
            k: Sample index.
            meas: The controller's measurements at the sample (the encoder among them).
            probe: The probe torques at the sample [N m].
        """
        est = self.observer.step(float(probe[0]), float(meas[self.index]), self.dt if k else None)
        self._k = k
        if est is not None:
            self.problem = est.problem
            if est.problem is None:
                self.estimate_hz = est.natural_frequency_hz

    def choose(self, j: int, segment):
        """The controller for a segment starting now (interpolated at the estimate).

        Args:
            j: Segment index.
            segment: The segment (:class:`~platvib.apps.control.runner.Segment`).
        """
        t = segment.first * self.dt
        self.history.append((t, self.estimate_hz))
        if not math.isfinite(self.estimate_hz):
            return self.fallback
        return self.schedule.controller_at(self.estimate_hz)

    def report(self, spec, qs, knot_t, q_starts, still_tool, keep) -> dict:
        """What the observer did: its estimates at the segment starts beside the frequency
        it would converge to at each segment's configuration (noise-free calibration).

        Args:
            spec: The model.
            qs: Configurations of the segments.
            knot_t: Their midpoint times [s].
            q_starts: Configurations at the segments' starts (when the estimate is read).
            still_tool: Tool ee_z on a still floor minus the rigid-body path [m] (the
                probe's and the motion's share).
            keep: Samples counted in the statistics.
        """
        from platvib.analysis.linear import linearize

        rate = 1.0 / self.dt
        t = np.arange(int(self.probe.calibration_s * rate)) / rate
        torque = self.signal(t)[:, 0]

        def truth(q):
            return _calibrated_frequency(linearize(spec, q), self.joint, t, torque)

        rows = []
        for (t0, est), q_mid, q_0, tk in zip(self.history, qs, q_starts, knot_t):
            rows.append(
                {
                    "start_s": float(t0),
                    "mid_s": float(tk),
                    "estimate_hz": None if not math.isfinite(est) else float(est),
                    "converged_value_at_start_hz": truth(q_0),
                    "converged_value_at_mid_hz": truth(q_mid),
                }
            )
        errors = [abs(r["estimate_hz"] / r["converged_value_at_start_hz"] - 1) for r in rows
                  if r["estimate_hz"] is not None]  # fmt: skip
        still = np.asarray(still_tool)[keep]
        return {
            "joint": self.joint,
            "probe_torque_rms_n_m": float(self.amplitude),
            "probe_band_hz": [float(v) for v in self.band],
            "drift": float(self.probe.drift),
            "schedule_nodes": [{"joint_value": v, "frequency_hz": f} for v, f in self.nodes],
            "segments": rows,
            "worst_relative_error": max(errors) if errors else None,
            "final_estimate_hz": None if not math.isfinite(self.estimate_hz) else self.estimate_hz,
            "problem": self.problem,
            "still_floor_tool_rms_m": float(np.std(still)) if still.size else None,
            "tuning": "the EKF of platvib.apps.estimation on the probe torque and the encoder",
        }
