"""Effective stiffness at an arm joint of the coupled linear model.

What the estimate is compared with: a 1-DOF impedance fit of a multi-DOF system
converges to the best 1-DOF model of the joint's response over the excited band, so
the model's prediction is :attr:`JointEstimate.fit`, the output-error least-squares
fit of the model's own noise-free response to the same torque (:func:`one_dof_fit`).
With the default chirp (an octave either side of the mode that dominates the joint's
driving-point response, stopping short of neighbouring modes), that fit and the
estimate sit at the dominant coupled mode's frequency (``mode``), not at the
locked-joint ``sqrt(K_ii/M_ii)/2pi`` (``locked``), which can be far off (paper model,
theta3: estimate 28.6 Hz, mode 28.7 Hz, locked joint 19.3 Hz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.analysis.linear import linearize
from platvib.analysis.statespace import first_order
from platvib.apps.estimation.batch import estimate
from platvib.apps.estimation.data import check_data
from platvib.apps.estimation.observer import ObserverSettings
from platvib.apps.estimation.results import QUANTITIES, EstimationResult
from platvib.apps.estimation.synthetic import _check_samples, _discrete, chirp, simulate_response
from platvib.errors import ArgumentError, EstimationError, OutputError
from platvib.model.damping import damping_ratio


# ---------------------------------------------------------------------------- arm joints
def joint_response(lin, joint: str, t, torque) -> np.ndarray:
    """Exact deflection of one joint of the coupled linear model under a torque at that joint.

    All free DOFs of ``lin`` move (``M q'' + C q' + K q = e_i tau``, the platform input held
    at zero); the torque is linearly interpolated between its samples, and the motion is
    integrated exactly by the matrix exponential of the model with the torque ramp.

    Args:
        lin: The linear model (:class:`platvib.analysis.linear.LinearModel`).
        joint: A free DOF of the model.
        t: Sample times [s] (need not be uniform).
        torque: Joint torque [N m] (or force [N] at a prismatic DOF).

    Returns:
        The joint's deflection from the equilibrium [rad or m], at rest at ``t[0]``.
    """
    from scipy.linalg import expm

    t = np.asarray(t, dtype=float)
    torque = np.asarray(torque, dtype=float)
    n = lin.n
    i = lin.free_names.index(joint)
    minv_e = np.linalg.solve(lin.M, np.eye(n)[:, i])
    A = np.zeros((2 * n + 2, 2 * n + 2))
    A[: 2 * n, : 2 * n] = first_order(lin.M, lin.C, lin.K)
    A[n : 2 * n, 2 * n] = minv_e
    A[2 * n, 2 * n + 1] = 1.0
    x = np.zeros(2 * n)
    y = np.zeros(t.size)
    cache: dict = {}
    for j in range(1, t.size):
        dt = float(t[j] - t[j - 1])
        key = round(dt, 15)
        mats = cache.get(key)
        if mats is None:
            E = expm(A * dt)
            mats = cache[key] = (
                E[: 2 * n, : 2 * n],
                E[: 2 * n, 2 * n] - E[: 2 * n, 2 * n + 1] / dt,
                E[: 2 * n, 2 * n + 1] / dt,
            )
        phi, g0, g1 = mats
        x = phi @ x + g0 * torque[j - 1] + g1 * torque[j]
        y[j] = x[i]
    return y


def _one_dof_response(t, f, m: float, b: float, k: float) -> np.ndarray:
    """:func:`simulate_response` from rest, by a recursive filter when sampling is uniform."""
    dt = np.diff(t)
    h = float(np.mean(dt))
    if np.ptp(dt) > 1e-9 * h:
        return simulate_response(t, f, m, b, k)
    from scipy.signal import lfilter, lfiltic, ss2tf

    f = np.asarray(f, dtype=float)
    phi, g0, g1 = _discrete(m, b, k, h)
    # x_n = phi x_n-1 + g0 f_n-1 + g1 f_n; with s_n = x_n - g1 f_n a standard state space
    # (s_n+1 = phi s_n + (phi g1 + g0) f_n, y_n = s_n[0] + g1[0] f_n), from s_0 = -g1 f_0
    num, den = ss2tf(phi, (phi @ g1 + g0)[:, None], np.array([[1.0, 0.0]]), [[g1[0]]])
    y = lfilter(num[0], den, f)
    s0 = -g1 * f[0]  # the free response from s_0, by the same recursion
    y0, y1 = s0[0], (phi @ s0)[0]
    free = np.empty_like(f)
    free[0] = y0
    if f.size > 1:
        free[1] = y1
    if f.size > 2:
        free[2:] = lfilter([1.0], den, np.zeros(f.size - 2), zi=lfiltic([1.0], den, [y1, y0]))[0]
    return y + free


def one_dof_fit(t, f, y, start: tuple[float, float, float]) -> dict:
    """The best 1-DOF model of a noise-free record: output-error least squares.

    Minimises ``sum (y - y_1dof(k, b, m))^2`` where ``y_1dof`` is the exact response of
    ``m y'' + b y' + k y = f`` from rest to the same (linearly interpolated) force. This is
    what the observer's estimate converges to on data from a system that is not 1-DOF
    (its innovations are output errors: the motion states carry no process noise).

    Args:
        t: Time [s].
        f: Force [N].
        y: Noise-free position [m].
        start: Starting ``(k, b, m)`` [SI].

    Returns:
        ``stiffness, damping, mass, natural_frequency_hz, damping_ratio`` and
        ``relative_residual`` (RMS of the output error over the RMS of ``y``).
    """
    from scipy.optimize import least_squares

    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    rms = float(np.sqrt(np.mean(y**2)))

    def residual(p):
        k, b, m = np.exp(p)
        return (_one_dof_response(t, f, m, b, k) - y) / rms

    start = np.log(np.maximum(np.asarray(start, dtype=float), 1e-300))
    sol = least_squares(residual, start, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    k, b, m = (float(v) for v in np.exp(sol.x))
    return {
        "stiffness": k,
        "damping": b,
        "mass": m,
        "natural_frequency_hz": math.sqrt(k / m) / (2 * math.pi),
        "damping_ratio": damping_ratio(b, k, m),
        "relative_residual": float(np.sqrt(np.mean(sol.fun**2))),
    }


@dataclass(frozen=True, eq=False)
class JointEstimate:
    """Effective stiffness and natural frequency at one joint: estimate vs the linear model.

    A torque at joint ``i`` of the coupled model (all free DOFs free) sees the driving-point
    dynamic stiffness ``D(w) = 1 / H_ii(w)``, ``H_ii = [(K - w^2 M + j w C)^-1]_ii``, which
    is not ``k - m w^2 + j b w`` for any constant ``k, b, m``. The 1-DOF observer therefore
    converges to the best 1-DOF fit of the joint's response over the excited band
    (:attr:`fit`, an output-error fit of the model's own response to the same torque); with
    a chirp over the band of the mode that dominates the joint, that fit lies near the
    mode's modal values (:attr:`mode`: ``f_r``, ``k_r = w_r^2 / phi_ir^2``,
    ``m_r = 1 / phi_ir^2`` with mass-normalised shapes), not at the locked-joint values
    (:attr:`locked`: ``K_ii, M_ii, C_ii``, every other DOF held).

    Attributes:
        joint: Joint (free DOF) name.
        result: The estimation run on the joint's torque and deflection.
        fit: The prediction the estimate must match: the best 1-DOF output-error fit of the
            coupled model's noise-free response to the torque (``stiffness, damping, mass``
            [N m/rad, N m s/rad, kg m^2 for a revolute joint], ``natural_frequency_hz``,
            ``damping_ratio``, ``relative_residual``: RMS output error / RMS response).
        mode: The dominant mode at the joint (largest peak ``phi_ir^2 / (2 zeta_r w_r^2)``
            of ``H_ii``): ``index``, ``natural_frequency_hz``, ``damping_ratio``, modal
            ``stiffness``, ``mass`` and ``damping`` seen at the joint.
        locked: The joint with the other DOFs locked: ``stiffness`` ``K_ii`` (springs and
            gravity), ``spring_stiffness``, ``mass`` ``M_ii``, ``damping`` ``C_ii``,
            ``natural_frequency_hz`` ``sqrt(K_ii/M_ii)/2pi``.
        band_hz: The chirp band [Hz] of the simulated torque (None for measured data).
        model_frequencies_hz: The coupled model's natural frequencies [Hz].
    """

    joint: str
    result: EstimationResult
    fit: dict
    mode: dict
    locked: dict
    band_hz: tuple[float, float] | None
    model_frequencies_hz: np.ndarray

    def errors(self) -> dict:
        """Relative errors of the final estimate against the model's prediction :attr:`fit`."""
        e = self.result.final
        return {name: getattr(e, name) / self.fit[name] - 1.0 for name in QUANTITIES}

    def summary(self) -> str:
        """A readable comparison: estimate, best 1-DOF fit, dominant mode, locked joint."""
        e = self.result.final
        rows = (
            ("natural_frequency_hz", "f_n [Hz]"),
            ("stiffness", "stiffness"),
            ("mass", "inertia"),
            ("damping", "damping"),
            ("damping_ratio", "damping ratio"),
        )
        band = (
            f"chirp {self.band_hz[0]:.4g}-{self.band_hz[1]:.4g} Hz"
            if self.band_hz
            else "measured torque"
        )
        m = self.mode
        lines = [
            f"joint {self.joint} ({band}); coupled model, all free DOFs free",
            f"  {'':14} {'estimate':>11} {'std':>9} {'1-DOF fit':>11} {'error':>8} "
            f"{'mode ' + str(m['index'] + 1):>11} {'locked':>11}",
        ]
        for name, label in rows:
            v = getattr(e, name)
            lines.append(
                f"  {label:14} {v:11.5g} {e.std[name]:9.2g} {self.fit[name]:11.5g} "
                f"{100 * (v / self.fit[name] - 1):+7.2f}% {m[name]:11.5g} "
                f"{self.locked[name]:11.5g}"
            )
        lines.append(
            f"  1-DOF fit output error {100 * self.fit['relative_residual']:.3g} % of the RMS "
            "response (the part of the joint's motion no 1-DOF model explains)"
        )
        lines.append(
            "  coupled model modes [Hz]: "
            + ", ".join(f"{v:.4g}" for v in self.model_frequencies_hz)
        )
        if e.problem:
            lines.append(f"  observer flag: {e.problem}")
            if e.problem.startswith("divergence: mean NIS"):
                lines.append(
                    "  (the joint is not a 1-DOF system: the innovations carry the 1-DOF fit's "
                    "output error, not only sensor noise, so the NIS is high and the std "
                    "understates the error; compare with the 1-DOF fit column)"
                )
        return "\n".join(lines)


def _dominant_mode(lin, i: int) -> tuple[dict, np.ndarray]:
    from platvib.analysis.modes import modes

    md = modes(lin)
    fr = np.asarray(md.natural_frequencies_hz, dtype=float)
    shapes = np.asarray(md.shapes, dtype=float)
    phi2 = shapes[i] ** 2
    w = 2 * math.pi * fr
    # modal damping phi_r^T C phi_r / (2 w_r) of the mass-normalised undamped shapes
    zeta = np.einsum("ir,ij,jr->r", shapes, lin.C, shapes) / (2 * np.maximum(w, 1e-300))
    peak = phi2 / (2 * np.maximum(zeta, 1e-6) * w**2)
    r = int(np.argmax(peak))
    mode = {
        "index": r,
        "natural_frequency_hz": float(fr[r]),
        "damping_ratio": float(zeta[r]),
        "stiffness": float(w[r] ** 2 / phi2[r]),
        "mass": float(1.0 / phi2[r]),
        "damping": float(2 * zeta[r] * w[r] / phi2[r]),
        "peak_share": peak / peak[r],
    }
    return mode, fr


def _mode_band(mode: dict, fr: np.ndarray, rate_hz: float) -> tuple[float, float]:
    """Chirp band around the dominant mode: an octave either side, stopping half-way (on a
    log scale) to a neighbouring mode that contributes 1 % or more of its peak."""
    r = mode["index"]
    f0 = fr[r]
    lo, hi = f0 / 2, 2 * f0
    share = mode["peak_share"]
    for j, fj in enumerate(fr):
        if j == r or share[j] < 0.01:
            continue
        mid = math.sqrt(f0 * fj)
        if fj < f0:
            lo = max(lo, mid)
        else:
            hi = min(hi, mid)
    return float(lo), float(min(hi, rate_hz / 4))


def _check_stable(fr, joint: str, source) -> None:
    if not np.all(np.isfinite(fr)) or np.any(fr <= 0):
        raise EstimationError(
            f"the linear model at {joint} is not stable (natural frequencies "
            f"{', '.join(f'{v:.4g}' for v in fr)} Hz): gravity exceeds the springs",
            file=source,
        )


def _locked(lin, i: int) -> dict:
    """The joint with every other DOF locked: ``K_ii, M_ii, C_ii`` and what follows."""
    k_ii, m_ii, c_ii = float(lin.K[i, i]), float(lin.M[i, i]), float(lin.C[i, i])
    return {
        "stiffness": k_ii,
        "spring_stiffness": float(lin.K_spring[i, i]),
        "mass": m_ii,
        "damping": c_ii,
        "natural_frequency_hz": math.sqrt(max(k_ii, 0.0) / m_ii) / (2 * math.pi),
        "damping_ratio": damping_ratio(c_ii, k_ii, m_ii) if k_ii > 0 else float("nan"),
    }


def _simulated_record(lin, joint, mode, fr, duration, rate_hz, band_hz, noise, seed):
    """A chirp torque around the dominant mode and the joint's noisy deflection."""
    f_r = mode["natural_frequency_hz"]
    rate_hz = max(1000.0, 10.0 * f_r) if rate_hz is None else float(rate_hz)
    duration = min(10.0, 5e4 / rate_hz) if duration is None else float(duration)
    n = _check_samples(duration, rate_hz)
    band = tuple(band_hz) if band_hz is not None else _mode_band(mode, fr, rate_hz)
    time = np.arange(n) / rate_hz
    torque = chirp(time, band[0], band[1], mode["stiffness"] * 1e-3)
    exact = joint_response(lin, joint, time, torque)
    rng = np.random.default_rng(seed)
    deflection = exact + noise * float(np.sqrt(np.mean(exact**2))) * rng.standard_normal(n)
    return time, torque, exact, deflection, band


def joint_estimate(
    spec,
    joint: str,
    q=None,
    *,
    config: str | None = None,
    torque=None,
    deflection=None,
    time=None,
    duration: float | None = None,
    rate_hz: float | None = None,
    band_hz: tuple[float, float] | None = None,
    noise: float = 1e-3,
    seed: int = 0,
    settings: ObserverSettings | None = None,
) -> JointEstimate:
    """Estimate the effective stiffness and natural frequency at one joint of a model.

    Without measurements, a chirp torque at the joint of the *coupled* linear model (all
    free DOFs free, platform input held) and the joint's deflection (:func:`joint_response`)
    with position noise; else the measurements. The 1-DOF observer then estimates ``k, b,
    m`` of ``tau = m q'' + b q' + k q`` (compared with what: the module docstring).

    Args:
        spec: The model (:class:`platvib.model.spec.ModelSpec`).
        joint: A free DOF of the model (e.g. ``"theta2"``).
        q: Arm joint values [rad or m]; default: the configuration ``config``.
        config: Configuration name.
        torque: Measured joint torque [N m] (with ``deflection`` and ``time``).
        deflection: Measured deflection [rad] from the equilibrium, at rest at the first
            sample (for the fit).
        time: Sample times [s] of the measurements.
        duration: Simulated time [s]; default 10 s, shortened to keep 50 000 samples.
        rate_hz: Simulation sample rate [Hz]; default ``max(1000, 10 f_r)``.
        band_hz: Chirp band [Hz]; default around the dominant mode (see above).
        noise: Position noise relative to its RMS (simulation).
        seed: Random seed (simulation).
        settings: Observer tuning; default ``ObserverSettings(drift=0, hold="foh",
            change_threshold=inf)`` (the linear model is time-invariant, so constant
            parameters are the matched assumption, with no change detector: the coupled
            response is not that of one DOF, which is not a change; and the simulated torque
            is linear between its samples).

    Raises:
        OutputError: ``joint`` is not a free DOF of the model.
        ArgumentError: only some of ``torque``, ``deflection``, ``time``; too many samples.
    """
    lin = linearize(spec, q, config=config)
    if joint not in lin.free_names:
        raise OutputError(
            f"unknown joint {joint!r} (free DOFs: {', '.join(lin.free_names)})",
            file=spec.source,
            field="joint",
        )
    i = lin.free_names.index(joint)
    locked = _locked(lin, i)
    mode, fr = _dominant_mode(lin, i)
    _check_stable(fr, joint, spec.source)
    # the simulated torque is linear between samples: the filter's matched hold is "foh"
    settings = settings or ObserverSettings(drift=0.0, hold="foh", change_threshold=math.inf)
    band = None
    if torque is None:
        if deflection is not None or time is not None:
            raise ArgumentError("give torque, deflection and time together", field="torque")
        time, torque, exact, deflection, band = _simulated_record(
            lin, joint, mode, fr, duration, rate_hz, band_hz, noise, seed
        )
    elif deflection is None or time is None:
        raise ArgumentError("give torque, deflection and time together", field="torque")
    names = ("time", "torque", "deflection")
    time, torque, deflection = check_data(time, torque, deflection, names=names)
    time = time - time[0]
    result = estimate(time, torque, deflection, settings, names=names, check=False)
    if band is None:
        exact = joint_response(lin, joint, time, torque)
    fit = one_dof_fit(time, torque, exact, (mode["stiffness"], mode["damping"], mode["mass"]))
    mode = {k: v for k, v in mode.items() if k != "peak_share"}
    return JointEstimate(joint, result, fit, mode, locked, band, fr)


__all__ = ["JointEstimate", "joint_estimate", "joint_response", "one_dof_fit"]
