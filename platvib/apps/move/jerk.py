"""Jerk-limited moves from ruckig (the unshaped alternative users compare against).

ruckig's time-optimal profile is piecewise constant in jerk, so its acceleration is
piecewise linear: the breakpoints and values come from the solver's own profile (phase
durations ``t`` and accelerations ``a``), not from sampling it.
"""

from __future__ import annotations

import math

import numpy as np

from platvib.apps.move.profiles import Profile, _compact
from platvib.errors import import_extra

__all__ = ["ruckig_move", "ruckig_profile"]


def ruckig_move(distance: float, vmax: float, amax: float, jerk: float) -> Profile:
    """ruckig's time-optimal rest-to-rest move within the limits.

    Args:
        distance: Signed distance [m].
        vmax: Speed limit [m/s].
        amax: Acceleration limit [m/s^2].
        jerk: Jerk limit [m/s^3].
    """
    ruckig = import_extra("ruckig", "move", "the jerk-limited comparison move")
    InputParameter, Result = ruckig.InputParameter, ruckig.Result
    Ruckig, Trajectory = ruckig.Ruckig, ruckig.Trajectory

    inp = InputParameter(1)
    inp.current_position = [0.0]
    inp.target_position = [float(distance)]
    inp.max_velocity = [float(vmax)]
    inp.max_acceleration = [float(amax)]
    inp.max_jerk = [float(jerk)]
    traj = Trajectory(1)
    result = Ruckig(1).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"internal: ruckig returned {result}")
    prof = traj.profiles[0][0]
    t = np.concatenate([[0.0], np.cumsum(prof.t)])
    return _compact(t, np.array(prof.a, dtype=float))


def ruckig_profile(
    distance: float, vmax: float, amax: float, duration: float
) -> tuple[Profile, float] | None:
    """The ruckig move within vmax/amax whose jerk limit makes it last ``duration``.

    Args:
        distance: Signed distance [m].
        vmax: Speed limit [m/s].
        amax: Acceleration limit [m/s^2].
        duration: The move time to match [s].

    Returns:
        ``(profile, jerk)``, or None when no jerk limit gives that duration (shorter than
        the time-optimal move).
    """
    hi = amax / 1e-4  # a ramp of 0.1 ms: the trapezoid
    if ruckig_move(distance, vmax, amax, hi).duration > duration * (1 + 1e-9):
        return None
    lo = hi
    while ruckig_move(distance, vmax, amax, lo).duration < duration:
        lo /= 4
        if lo < 1e-9:
            return None
    for _ in range(80):  # duration falls as the jerk limit rises
        mid = math.sqrt(lo * hi)
        if ruckig_move(distance, vmax, amax, mid).duration > duration:
            lo = mid
        else:
            hi = mid
        if hi / lo - 1 < 1e-10:
            break
    return ruckig_move(distance, vmax, amax, hi), hi
