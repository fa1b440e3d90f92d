"""Inputs of the time-domain simulation: sines, chirps and sampled ground profiles.

Every input is a callable ``t -> (x, x', x'')`` (shape ``t.shape + (3,)``) [m, m/s, m/s^2].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from platvib.constants import TWO_PI
from platvib.errors import ArgumentError

__all__ = ["TWO_PI", "Chirp", "Profile", "Sine", "check_finite", "check_positive"]


def _smootherstep(t: np.ndarray, duration: float) -> tuple[np.ndarray, ...]:
    """Envelope 0 -> 1 over ``duration`` (C2: 10s^3 - 15s^4 + 6s^5) with two derivatives."""
    if duration <= 0:
        one = np.ones_like(t)
        return one, np.zeros_like(t), np.zeros_like(t)
    s = np.clip(t / duration, 0.0, 1.0)
    r = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
    inside = (t > 0) & (t < duration)
    r1 = np.where(inside, 30.0 * s * s * (1.0 - s) ** 2 / duration, 0.0)
    r2 = np.where(inside, 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / duration**2, 0.0)
    return r, r1, r2


def _modulate(env, carrier) -> np.ndarray:
    """``(x, x', x'')`` of the product of an envelope and a carrier, each ``(v, v', v'')``."""
    r, r1, r2 = env
    c, c1, c2 = carrier
    return np.stack([r * c, r1 * c + r * c1, r2 * c + 2.0 * r1 * c1 + r * c2], axis=-1)


@dataclass(frozen=True)
class Sine:
    """A sine input ``x = A r(t) sin(omega t)`` with a smooth (C2) ramp ``r`` from 0 to 1.

    Attributes:
        amplitude_m: Amplitude A [m].
        frequency_hz: Frequency [Hz].
        ramp_s: Ramp duration [s] (0: no ramp).
    """

    amplitude_m: float
    frequency_hz: float
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        check_positive("frequency_hz", self.frequency_hz)
        check_finite("amplitude_m", self.amplitude_m)
        if not self.ramp_s >= 0:
            raise ArgumentError(f"must be >= 0, got {self.ramp_s}", field="ramp_s")

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Displacement, velocity, acceleration at times ``t`` [s], shape ``t.shape + (3,)``."""
        t = np.asarray(t, dtype=float)
        w = TWO_PI * self.frequency_hz
        s, c = np.sin(w * t), np.cos(w * t)
        a = self.amplitude_m
        return _modulate(_smootherstep(t, self.ramp_s), (a * s, a * w * c, -a * w * w * s))


@dataclass(frozen=True)
class Chirp:
    """A linear chirp ``x = A r(t) sin(phi(t))`` sweeping ``f0 -> f1`` over ``duration_s``.

    Attributes:
        amplitude_m: Amplitude [m].
        f0_hz: Start frequency [Hz].
        f1_hz: End frequency [Hz] (held after ``duration_s``).
        duration_s: Sweep duration [s].
        ramp_s: Smooth ramp of the amplitude [s].
    """

    amplitude_m: float
    f0_hz: float
    f1_hz: float
    duration_s: float
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        check_positive("f0_hz", self.f0_hz)
        check_positive("f1_hz", self.f1_hz)
        check_positive("duration_s", self.duration_s)
        check_finite("amplitude_m", self.amplitude_m)

    def frequency_at(self, t: np.ndarray) -> np.ndarray:
        """Instantaneous frequency [Hz].

        Args:
            t: Times [s].
        """
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration_s)
        return self.f0_hz + (self.f1_hz - self.f0_hz) * t / self.duration_s

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Displacement, velocity, acceleration at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        rate = (self.f1_hz - self.f0_hz) / self.duration_s
        tc = np.clip(t, 0.0, self.duration_s)
        phase = TWO_PI * (self.f0_hz * tc + 0.5 * rate * tc * tc)
        phase = phase + TWO_PI * self.f1_hz * (t - tc)
        w = TWO_PI * self.frequency_at(t)
        w1 = np.where((t > 0) & (t < self.duration_s), TWO_PI * rate, 0.0)
        a = self.amplitude_m
        s, c = np.sin(phase), np.cos(phase)
        return _modulate(
            _smootherstep(t, self.ramp_s), (a * s, a * w * c, a * (w1 * c - w * w * s))
        )


@dataclass(frozen=True, eq=False)
class Profile:
    """A sampled ground profile: displacement samples, interpolated by a C2 cubic spline.

    Attributes:
        time_s: Sample times [s], strictly increasing.
        displacement_m: Ground displacement at those times [m] (held before and after).
    """

    time_s: np.ndarray
    displacement_m: np.ndarray
    _spline: object = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from scipy.interpolate import CubicSpline

        t = np.asarray(self.time_s, dtype=float)
        x = np.asarray(self.displacement_m, dtype=float)
        if t.ndim != 1 or t.shape != x.shape or t.size < 4:
            raise ArgumentError(
                "time_s and displacement_m must be 1-D of the same length >= 4", field="profile"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x)) and np.all(np.diff(t) > 0)):
            raise ArgumentError(
                "times must be finite and strictly increasing, displacements finite",
                field="profile",
            )
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "displacement_m", x)
        object.__setattr__(self, "_spline", CubicSpline(t, x, bc_type="clamped"))

    @classmethod
    def from_road(cls, distance_m, height_m, speed_m_s: float) -> Profile:
        """A road height profile over distance [m] driven over at constant speed [m/s]."""
        check_positive("speed_m_s", speed_m_s)
        return cls(np.asarray(distance_m, dtype=float) / speed_m_s, np.asarray(height_m))

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Displacement, velocity, acceleration at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, self.time_s[0], self.time_s[-1])
        inside = (t >= self.time_s[0]) & (t <= self.time_s[-1])
        sp = self._spline
        return np.stack(
            [sp(tc), np.where(inside, sp(tc, 1), 0.0), np.where(inside, sp(tc, 2), 0.0)], axis=-1
        )


def check_positive(name: str, value: float) -> None:
    """Raise ArgumentError unless ``value`` is a finite number > 0 (``name``: the field).

    Args:
        name: Name of the value (for messages) or of the signal.
        value: The value to check.
    """
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ArgumentError(f"must be a finite number > 0, got {value!r}", field=name)


def check_finite(name: str, value: float) -> None:
    """Raise ArgumentError unless ``value`` is a finite number (``name``: the field).

    Args:
        name: Name of the value (for messages) or of the signal.
        value: The value to check.
    """
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise ArgumentError(f"must be a finite number, got {value!r}", field=name)
