"""Platform acceleration profiles: piecewise linear in time, rest to rest.

A :class:`Profile` is the platform's acceleration along one axis at breakpoints, linear
between them (a step is two breakpoints at the same time). Velocity and position follow
exactly (piecewise quadratic and cubic). Built from a rest-to-rest move
(:func:`rest_to_rest`: trapezoidal velocity, or jerk-limited with ``jerk``), from a CSV of
acceleration against time (:func:`from_csv`), or by convolving a profile with an input
shaper's impulses (:func:`shaped`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from platvib.errors import ArgumentError

__all__ = ["Profile", "from_csv", "rest_to_rest", "sampled", "shaped"]


@dataclass(frozen=True)
class Profile:
    """A piecewise-linear acceleration against time.

    Attributes:
        time_s: Breakpoints, non-decreasing, from 0 [s].
        acceleration: Acceleration at each breakpoint [m/s^2 or rad/s^2].
    """

    time_s: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.time_s, dtype=float)
        a = np.asarray(self.acceleration, dtype=float)
        if t.ndim != 1 or t.shape != a.shape or t.size < 2:
            raise ArgumentError("a profile needs matching time and acceleration, 2 or more")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
            raise ArgumentError("a profile's samples must be finite")
        if np.any(np.diff(t) < 0):
            raise ArgumentError("a profile's times must not decrease")
        if t[-1] - t[0] > 2 * MAX_DURATION_S:  # a move's shaped copy may add a little
            raise ArgumentError(
                f"a profile of {t[-1] - t[0]:.3g} s (at most {2 * MAX_DURATION_S:g} s)",
                field="profile",
            )
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "acceleration", a)

    @property
    def duration(self) -> float:
        """End time of the profile [s]."""
        return float(self.time_s[-1])

    def integrals(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact velocity and position at the breakpoints (from rest at 0)."""
        dt = np.diff(self.time_s)
        a0, a1 = self.acceleration[:-1], self.acceleration[1:]
        dv = dt * (a0 + a1) / 2
        v = np.concatenate([[0.0], np.cumsum(dv)])
        dx = v[:-1] * dt + dt * dt * (2 * a0 + a1) / 6
        return v, np.concatenate([[0.0], np.cumsum(dx)])

    def at(self, t: np.ndarray) -> np.ndarray:
        """Acceleration at times ``t`` (0 outside the profile; at a step, one of its values).

        Args:
            t: Times [s].
        """
        t = np.asarray(t, dtype=float)
        return np.interp(t, self.time_s, self.acceleration, left=0.0, right=0.0)

    def peak_velocity(self) -> float:
        """The largest |velocity| over the profile (at breakpoints or where a = 0) [m/s]."""
        v, _ = self.integrals()
        best = float(np.max(np.abs(v)))
        t, a = self.time_s, self.acceleration
        for k in np.nonzero((a[:-1] * a[1:] < 0) & (t[1:] > t[:-1]))[0]:  # a crosses 0 in k
            frac = a[k] / (a[k] - a[k + 1])
            h = frac * (t[k + 1] - t[k])
            best = max(
                best, abs(v[k] + a[k] * h + (a[k + 1] - a[k]) / (t[k + 1] - t[k]) * h * h / 2)
            )
        return best


def _check_limits(distance: float, vmax: float, amax: float, jerk: float | None) -> None:
    for name, value in (("vmax", vmax), ("amax", amax)):
        if not (math.isfinite(value) and value > 0):
            raise ArgumentError(f"must be positive, got {value:g}", field=name)
    if not (math.isfinite(distance) and distance != 0):
        raise ArgumentError(
            f"must be a finite non-zero distance, got {distance:g}", field="distance"
        )
    if jerk is not None and not (math.isfinite(jerk) and jerk > 0):
        raise ArgumentError(f"must be positive, got {jerk:g}", field="jerk")


def _accel_phase(v: float, amax: float, jerk: float | None) -> tuple[float, float, float]:
    """``(ramp, hold, a_peak)`` of the phase that takes the platform from rest to speed v."""
    if jerk is None:
        return 0.0, v / amax, amax
    if v >= amax * amax / jerk:  # reaches amax: ramp, hold at amax, ramp down
        return amax / jerk, v / amax - amax / jerk, amax
    ramp = math.sqrt(v / jerk)
    return ramp, 0.0, jerk * ramp


#: The longest move or ground input taken [s] (its sampled profile and settle grids stay
#: within tens of MB), and the smallest settle tolerance [m] (a picometre: below it the
#: settle horizon grows without a measurable meaning).
MAX_DURATION_S = 600.0
MIN_TOLERANCE_M = 1e-12
#: The largest acceleration a profile file may hold [m/s^2] (1e5 g; past it the modal
#: weights of the response overflow).
MAX_ACCELERATION = 1e6


def rest_to_rest(distance: float, vmax: float, amax: float, jerk: float | None = None) -> Profile:
    """The time-optimal rest-to-rest move within the limits (trapezoid or jerk-limited).

    Args:
        distance: Signed distance [m or rad].
        vmax: Speed limit [m/s], positive.
        amax: Acceleration limit [m/s^2], positive.
        jerk: Jerk limit [m/s^3], or None for steps of acceleration.

    Returns:
        The acceleration profile (steps are two breakpoints at one time).

    Raises:
        ArgumentError: a limit not positive, a distance of 0.
    """
    _check_limits(distance, vmax, amax, jerk)
    d = abs(distance)

    def reach(v: float) -> float:  # distance of accelerating to v and braking back
        ramp, hold, _ = _accel_phase(v, amax, jerk)
        return v * (2 * ramp + hold)

    v, cruise = vmax, None
    if reach(vmax) > d:  # never reaches vmax: the peak speed that covers d exactly
        lo, hi = 0.0, vmax
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if reach(mid) < d else (lo, mid)
        v, cruise = 0.5 * (lo + hi), 0.0
    ramp, hold, peak = _accel_phase(v, amax, jerk)
    if cruise is None:
        cruise = (d - reach(v)) / v
    t_acc = 2 * ramp + hold
    sign = math.copysign(1.0, distance)
    half = [(0.0, 0.0), (ramp, peak), (ramp + hold, peak), (t_acc, 0.0)]
    points = half + [(t_acc + cruise + t, -a) for t, a in half]
    if 2 * t_acc + cruise > MAX_DURATION_S:
        raise ArgumentError(
            f"a move of {2 * t_acc + cruise:.3g} s (at most {MAX_DURATION_S:g} s): distance"
            f" {distance:g} at vmax {vmax:g}, amax {amax:g}",
            field="distance",
        )
    t = np.array([p[0] for p in points])
    a = sign * np.array([p[1] for p in points])
    return _compact(t, a)


def _compact(t: np.ndarray, a: np.ndarray) -> Profile:
    """Drop repeated breakpoints: equal neighbours, and the inner ones of three or more at
    one time (a step needs only its two ends)."""
    keep = np.ones(t.size, dtype=bool)
    keep[1:] &= ~((t[1:] == t[:-1]) & (a[1:] == a[:-1]))
    t, a = t[keep], a[keep]
    inner = np.zeros(t.size, dtype=bool)
    inner[1:-1] = (t[1:-1] == t[:-2]) & (t[1:-1] == t[2:])
    return Profile(time_s=t[~inner], acceleration=a[~inner] + 0.0)


def shaped(profile: Profile, times_s: Sequence[float], amplitudes: Sequence[float]) -> Profile:
    """The profile convolved with impulses ``sum_i A_i delta(t - t_i)`` (exactly: breakpoints
    of every shifted copy, the copies summed there).

    Args:
        profile: The unshaped profile.
        times_s: Impulse times [s], from 0.
        amplitudes: Impulse amplitudes (summing to 1 keeps the distance).
    """
    times_s = np.asarray(times_s, dtype=float)
    amplitudes = np.asarray(amplitudes, dtype=float)
    knots = np.unique((profile.time_s[None, :] + times_s[:, None]).ravel())
    t, a = profile.time_s, profile.acceleration
    snap = 1e-12 * max(1.0, float(t[-1] + times_s[-1]))
    acc, left = np.zeros(knots.size), np.zeros(knots.size)
    for t_i, a_i in zip(times_s, amplitudes):  # one copy at a time: memory O(knots), not
        shifted = knots - t_i  # O(impulses x knots) (a 256-impulse shaper took 1.6 GB)
        # x - t_i may miss a breakpoint t_j of the copy by rounding: snap it (a step must be
        # seen on the side it is on)
        near = np.clip(np.searchsorted(t, shifted), 1, t.size - 1)
        for cand in (near - 1, near):
            close = np.abs(shifted - t[cand]) <= snap
            shifted[close] = t[cand[close]]
        acc += a_i * _limit(t, a, shifted, "right")
        left += a_i * _limit(t, a, shifted, "left")
    steps = np.nonzero(np.abs(left - acc) > 1e-12 * max(1.0, float(np.max(np.abs(acc)))))[0]
    t = np.insert(knots, steps, knots[steps])
    a = np.insert(acc, steps, left[steps])
    return _compact(t, a)


def _limit(t: np.ndarray, a: np.ndarray, x: np.ndarray, side: str) -> np.ndarray:
    """Limit from the right (``side="right"``) or left of the piecewise-linear ``(t, a)`` at
    ``x`` (0 outside; a pair of breakpoints at one time is a step)."""
    idx = np.searchsorted(t, x, side=side)  # right: first t > x; left: first t >= x
    out = np.zeros(x.size)
    inside = (idx > 0) & (idx < t.size)
    i = idx[inside]
    t0, t1, a0, a1 = t[i - 1], t[i], a[i - 1], a[i]  # t0 <= x < t1 (right), t0 < x <= t1
    out[inside] = a0 + (a1 - a0) * (x[inside] - t0) / (t1 - t0)
    return out


def sampled(profile: Profile, max_step_s: float = 1e-3) -> Profile:
    """The same profile with breakpoints at most ``max_step_s`` apart (the JSON's form).

    Args:
        profile: The profile.
        max_step_s: Largest step between breakpoints [s].
    """
    t, a = profile.time_s, profile.acceleration
    out_t, out_a = [t[:1]], [a[:1]]
    for k in range(t.size - 1):
        h = t[k + 1] - t[k]
        n = max(int(math.ceil(h / max_step_s - 1e-9)), 1) if h > 0 else 1
        frac = np.arange(1, n + 1) / n
        inner = t[k] + frac[:-1] * h
        out_t.append(np.append(inner[inner < t[k + 1]], t[k + 1]))  # never past the next
        out_a.append(np.append(a[k] + frac[:-1][inner < t[k + 1]] * (a[k + 1] - a[k]), a[k + 1]))
    return Profile(time_s=np.concatenate(out_t), acceleration=np.concatenate(out_a))


def from_csv(path: str, *, rest_tol: float = 1e-6, max_gap_s: float = 0.01) -> Profile:
    """A profile from a CSV of ``time_s, acceleration_m_s2`` (header line optional).

    The platform must start and end at rest: the acceleration 0 at both ends, the velocity
    back to 0 at the end (within ``rest_tol`` of the peak speed); times increase with no
    gap over ``max_gap_s``.

    Args:
        path: The CSV file.
        rest_tol: Relative tolerance on "at rest" (of the peak |velocity|).
        max_gap_s: Largest step between samples [s].

    Raises:
        ArgumentError: unreadable file, not at rest at the end, a gap, decreasing times.
    """
    try:
        data = np.genfromtxt(path, delimiter=",", names=None, comments="#", invalid_raise=True)
    except (OSError, ValueError) as exc:
        detail = " ".join(str(exc).split())  # numpy's message spans lines
        raise ArgumentError(
            f"{path}: cannot read the profile ({detail})", field="profile"
        ) from None
    if data.ndim == 2 and np.all(np.isnan(data[0])):
        data = data[1:]
    if data.ndim != 2 or data.shape[1] < 2 or data.shape[0] < 2 or np.isnan(data).any():
        raise ArgumentError(
            f"{path}: needs two numeric columns time_s, acceleration_m_s2", field="profile"
        )
    t, a = data[:, 0], data[:, 1]
    if not np.all(np.isfinite(data[:, :2])):
        raise ArgumentError(f"{path}: a time or acceleration is not finite", field="profile")
    if np.max(np.abs(a)) < 1e-9:
        raise ArgumentError(
            f"{path}: the profile does not move the platform (peak acceleration"
            f" {np.max(np.abs(a)):.3g} m/s^2)",
            field="profile",
        )
    if np.max(np.abs(a)) > MAX_ACCELERATION:
        raise ArgumentError(
            f"{path}: an acceleration of {np.max(np.abs(a)):.3g} m/s^2 (at most"
            f" {MAX_ACCELERATION:.0e}: no platform's)",
            field="profile",
        )
    if np.any(np.diff(t) <= 0):
        raise ArgumentError(f"{path}: times must increase", field="profile")
    gap = float(np.max(np.diff(t)))
    if gap > max_gap_s:
        raise ArgumentError(
            f"{path}: a gap of {gap:g} s between samples (at most {max_gap_s:g} s)",
            field="profile",
        )
    profile = Profile(time_s=t - t[0], acceleration=a)
    v, _ = profile.integrals()
    scale = max(float(np.max(np.abs(v))), 1e-12)
    peak_a = max(float(np.max(np.abs(a))), 1e-12)
    if abs(a[0]) > rest_tol * peak_a or abs(a[-1]) > rest_tol * peak_a:
        raise ArgumentError(
            f"{path}: the acceleration must be 0 at both ends (got {a[0]:g}, {a[-1]:g})",
            field="profile",
        )
    if abs(v[-1]) > rest_tol * scale:
        raise ArgumentError(
            f"{path}: the profile does not end at rest (final velocity {v[-1]:g} m/s)",
            field="profile",
        )
    return profile
