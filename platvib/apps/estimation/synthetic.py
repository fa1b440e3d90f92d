"""Simulated 1-DOF records for the demo (exact for a linearly interpolated force)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.errors import ArgumentError
from platvib.model import damping as damping_rule

#: Most samples :func:`simulate` (and the simulated joint record) will generate: about 100 s
#: of filtering and 0.3 GB of history; more is refused as an argument error.
MAX_SIMULATED_SAMPLES = 1_000_000


# ---------------------------------------------------------------------------- simulation
@dataclass(frozen=True, eq=False)
class SyntheticData:
    """A simulated 1-DOF record for tests and the demo.

    Attributes:
        time: [s]. force: measured force [N]. position: measured position [m].
        position_true: noise-free position [m].
        stiffness: true k at every sample [N/m]. damping: b [N s/m]. mass: m [kg].
        noise: position noise std [m]. force_noise: force noise std [N].
    """

    time: np.ndarray
    force: np.ndarray
    position: np.ndarray
    position_true: np.ndarray
    stiffness: np.ndarray
    damping: float
    mass: float
    noise: float
    force_noise: float

    @property
    def natural_frequency_hz(self) -> np.ndarray:
        """True natural frequency at every sample [Hz]."""
        return np.sqrt(self.stiffness / self.mass) / (2 * math.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        """True damping ratio at every sample."""
        return damping_rule.damping_ratio(self.damping, self.stiffness, self.mass)

    def truth(self, index: int = -1) -> dict:
        """True values at a sample, by the names of :data:`QUANTITIES`.

        Args:
            index: The sample.
        """
        return {
            "stiffness": float(self.stiffness[index]),
            "damping": float(self.damping),
            "mass": float(self.mass),
            "natural_frequency_hz": float(self.natural_frequency_hz[index]),
            "damping_ratio": float(self.damping_ratio[index]),
        }


def _discrete(m: float, b: float, k: float, dt: float):
    from scipy.linalg import expm

    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[1, 0] = -k / m
    A[1, 1] = -b / m
    A[1, 2] = 1.0 / m
    A[2, 3] = 1.0
    E = expm(A * dt)
    # w = (y, v, f0, (f1 - f0)/dt) -> (y, v):  x1 = Phi x0 + g0 f0 + g1 f1
    phi = E[:2, :2]
    g0 = E[:2, 2] - E[:2, 3] / dt
    g1 = E[:2, 3] / dt
    return phi, g0, g1


def _check_samples(duration: float, rate_hz: float, names=("duration", "rate_hz")) -> int:
    """Samples of a simulated record, refusing more than :data:`MAX_SIMULATED_SAMPLES`."""
    for name, v in zip(names, (duration, rate_hz)):
        if not (math.isfinite(v) and v > 0):
            raise ArgumentError(f"must be a positive number, got {v!r}", field=name)
    n = duration * rate_hz + 1
    if not n <= MAX_SIMULATED_SAMPLES:
        raise ArgumentError(
            f"duration {duration:g} s x rate {rate_hz:g} Hz is {n:.3g} samples; at most "
            f"{MAX_SIMULATED_SAMPLES:,} can be simulated (shorten the duration or lower the rate)",
            field=f"{names[0]}/{names[1]}",
        )
    return int(round(n - 1)) + 1


def chirp(t, f_start_hz: float, f_end_hz: float, amplitude: float = 1.0) -> np.ndarray:
    """Logarithmic chirp force from ``f_start_hz`` to ``f_end_hz`` over the span of ``t`` [N].

    Args:
        t: Sample times [s].
        f_start_hz: Start frequency [Hz].
        f_end_hz: End frequency [Hz].
        amplitude: Force amplitude [N].
    """
    t = np.asarray(t, dtype=float) - float(t[0])
    duration = float(t[-1]) if t[-1] > 0 else 1.0
    ratio = f_end_hz / f_start_hz
    if abs(ratio - 1.0) < 1e-12:
        phase = 2 * math.pi * f_start_hz * t
    else:
        lr = math.log(ratio)
        phase = 2 * math.pi * f_start_hz * duration / lr * (ratio ** (t / duration) - 1.0)
    return amplitude * np.sin(phase)


def simulate_response(t, force, mass: float, damping: float, stiffness, y0=0.0, v0=0.0):
    """Exact response of ``m y'' + b y' + k y = f`` to a linearly interpolated force.

    Args:
        t: Sample times [s] (need not be uniform).
        force: Force samples [N].
        mass: m [kg].
        damping: b [N s/m].
        stiffness: k [N/m], a number or one value per sample (held over each interval).
        y0: Initial position [m].
        v0: Initial velocity [m/s].

    Returns:
        Position samples [m].
    """
    t = np.asarray(t, dtype=float)
    force = np.asarray(force, dtype=float)
    k_arr = np.broadcast_to(np.asarray(stiffness, dtype=float), t.shape)
    y = np.empty_like(t)
    x = np.array([y0, v0], dtype=float)
    y[0] = y0
    cache: dict = {}
    for i in range(1, t.size):
        dt = t[i] - t[i - 1]
        key = (float(k_arr[i - 1]), round(dt, 15))
        mats = cache.get(key)
        if mats is None:
            mats = cache[key] = _discrete(mass, damping, key[0], dt)
        phi, g0, g1 = mats
        x = phi @ x + g0 * force[i - 1] + g1 * force[i]
        y[i] = x[0]
    return y


def simulate(
    *,
    mass: float = 1.0,
    damping: float | None = None,
    stiffness: float = 1.0e4,
    damping_ratio: float = 0.05,
    duration: float = 10.0,
    rate_hz: float = 1000.0,
    excitation: str = "chirp",
    band_hz: tuple[float, float] | None = None,
    amplitude: float | None = None,
    noise: float = 1e-3,
    force_noise: float = 0.0,
    stiffness_step: float | None = None,
    seed: int = 0,
) -> SyntheticData:
    """Simulate a 1-DOF system under a chirp or random force with sensor noise.

    Every argument is keyword-only: the order of mass, damping and stiffness changed once
    (it was stiffness, mass, damping), and a positional call must not silently swap them.

    Args:
        mass: m [kg].
        damping: b [N s/m]; None: from ``damping_ratio``.
        stiffness: k [N/m].
        damping_ratio: zeta, used when ``damping`` is None.
        duration: [s].
        rate_hz: Sample rate [Hz].
        excitation: ``"chirp"`` (logarithmic over ``band_hz``) or ``"random"`` (white).
        band_hz: Chirp band [Hz]; default ``(f_n/5, min(4 f_n, rate/4))``.
        amplitude: Force amplitude [N]; default ``k * 1 mm``.
        noise: Position noise std relative to the RMS of the true position.
        force_noise: Force noise std relative to the RMS of the force.
        stiffness_step: Relative change of k half-way (0.2: +20 %), or None.
        seed: Random seed.
    """
    for name, v in (("stiffness", stiffness), ("mass", mass), ("duration", duration)):
        if not (math.isfinite(v) and v > 0):
            raise ArgumentError(f"must be positive, got {v!r}", field=name)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ArgumentError(f"must be positive, got {rate_hz!r}", field="rate_hz")
    if excitation not in ("chirp", "random"):
        raise ArgumentError(
            f"unknown excitation {excitation!r} (choose chirp or random)", field="excitation"
        )
    _check_samples(duration, rate_hz)
    rng = np.random.default_rng(seed)
    b = damping_rule.joint_damping(stiffness, damping, damping_ratio, mass)
    n = int(round(duration * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    fn = math.sqrt(stiffness / mass) / (2 * math.pi)
    amp = stiffness * 1e-3 if amplitude is None else float(amplitude)
    if excitation == "chirp":
        lo, hi = band_hz or (fn / 5, min(4 * fn, rate_hz / 4))
        force = chirp(t, lo, hi, amp)
    else:
        force = amp * rng.standard_normal(n)
    k = np.full(n, float(stiffness))
    if stiffness_step is not None:
        k[n // 2 :] *= 1.0 + stiffness_step
    y_true = simulate_response(t, force, mass, b, k)
    sy = noise * float(np.sqrt(np.mean(y_true**2)))
    sf = force_noise * float(np.sqrt(np.mean(force**2)))
    y = y_true + sy * rng.standard_normal(n)
    f_meas = force + sf * rng.standard_normal(n) if sf > 0 else force.copy()
    return SyntheticData(
        time=t,
        force=f_meas,
        position=y,
        position_true=y_true,
        stiffness=k,
        damping=b,
        mass=float(mass),
        noise=sy,
        force_noise=sf,
    )


__all__ = ["MAX_SIMULATED_SAMPLES", "SyntheticData", "chirp", "simulate", "simulate_response"]
