"""A shaper scheduled on the modes along the arm's path while the platform drives.

When the arm moves during the drive its modes move with it, and a shaper tuned at the start
pose leaves vibration where the modes have moved away. The formulation here rests on two
facts of a lightly damped, slowly varying oscillator:

- the vibration of a move is born at its acceleration edges (the rise and the fall of each
  acceleration pulse): between them the input is smooth and slow beside the mode;
- once born (or cancelled), a mode's amplitude is an adiabatic invariant (its action
  ``E / omega`` is kept while the frequency drifts slowly against one period), so vibration
  cancelled where it is born stays cancelled; it is not excited again by the drift.

So each edge is shaped on the modes at the pose the arm has while that edge is being shaped
(the middle of its window: the edge's own ramp plus the shaper), not on one pose for the
whole move. The profile is split into its acceleration pulses (between instants of zero
acceleration); each pulse is cut at its peak (the middle of its plateau) into a rising
component ``R`` (the pulse up to the cut, then held at the peak ``a_p``) and a falling one
``F`` (``a_p - a`` after the cut), ``pulse = R - F``. ``R`` is shaped by the shaper designed
at its edge's pose, ``F`` by the one at its own, and ``F`` is delayed by
``d = tau_R - tau_F`` (the shapers' mean delays) so that the pulse keeps its velocity change;
the last pulse is then shifted in time so that the move keeps its distance (a pulse shifted
by ``s`` moves the end point by ``-dv s`` exactly). The move therefore stays rest to rest
over the same distance; since each component goes monotonically from 0 to ``a_p`` its
shaped form does too, and the commanded acceleration stays within the unshaped one's peak
(checked; a warning if not). The poses depend on the delays and the delays on the shapers:
three fixed-point passes.

With the start pose equal to the end pose every edge gets the same shaper, ``d = 0`` and the
shift is 0: the scheduled profile is the fixed shaper's convolution exactly.

What is left: each edge's window is shaped on one pose (its middle), so the drift of the
modes across one window is not followed (its error is second order in the drift for a
linear drift); and the arm's own motion excites the structure (the joint servos' reaction on
the platform), which no platform shaper can cancel: :func:`compare_drives` runs the arm
moving alone (the platform still) in the same simulator and gives, beside each drive's total
residual, its drive residual, the deviation minus the arm-alone run's: the vibration the
platform's motion causes, by which the shapers are compared.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from platvib.apps.move.profiles import Profile
from platvib.apps.move.shapers import Shaper
from platvib.errors import ArgumentError

__all__ = ["ScheduledMove", "scheduled_profile", "pulses"]


@dataclass(frozen=True)
class ScheduledMove:
    """A profile shaped edge by edge.

    Attributes:
        profile: The commanded acceleration.
        shapers: One per edge, in time order (rise and fall of each pulse).
        edge_times_s: The time each edge's shaper was designed at [s].
        warnings: What the user must know.
    """

    profile: Profile
    shapers: tuple[Shaper, ...]
    edge_times_s: tuple[float, ...]
    warnings: tuple[str, ...] = ()


def _value(t: np.ndarray, a: np.ndarray, x: np.ndarray, side: str) -> np.ndarray:
    """Right or left limit at ``x`` of the piecewise-linear ``(t, a)``, 0 before ``t[0]``
    and held at ``a[-1]`` after ``t[-1]``."""
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    if side == "right":
        k = np.searchsorted(t, x, side="right") - 1
        lo, hi = np.clip(k, 0, t.size - 1), np.clip(k + 1, 0, t.size - 1)
    else:
        k = np.searchsorted(t, x, side="left")
        lo, hi = np.clip(k - 1, 0, t.size - 1), np.clip(k, 0, t.size - 1)
    h = t[hi] - t[lo]
    w = np.where(h > 0, (x - t[lo]) / np.where(h > 0, h, 1.0), 0.0)
    out[:] = a[lo] + w * (a[hi] - a[lo])
    before = x < t[0] if side == "right" else x <= t[0]
    out[before] = 0.0
    after = x >= t[-1] if side == "right" else x > t[-1]
    out[after] = a[-1]
    return out


def pulses(profile: Profile, eps: float = 1e-12) -> list[tuple[np.ndarray, np.ndarray]]:
    """The acceleration pulses of a profile: ``(t, a)`` pieces that start and end at zero
    acceleration and do not change sign (zero crossings inserted).

    Args:
        profile: A rest-to-rest profile.
        eps: Accelerations below this times the peak count as zero.
    """
    t, a = list(profile.time_s), list(profile.acceleration)
    tol = eps * max(float(np.max(np.abs(profile.acceleration))), 1e-300)
    tt, aa = [t[0]], [a[0]]
    for t1, a1 in zip(t[1:], a[1:]):
        t0, a0 = tt[-1], aa[-1]
        if a0 * a1 < 0 and abs(a0) > tol and abs(a1) > tol:
            tc = t0 if t1 == t0 else t0 + (t1 - t0) * a0 / (a0 - a1)
            tt.append(tc)
            aa.append(0.0)
        tt.append(t1)
        aa.append(a1)
    tt, aa = np.array(tt), np.array(aa)
    aa[np.abs(aa) <= tol] = 0.0
    zero = np.nonzero(aa == 0.0)[0]
    out = []
    for i, j in zip(zero[:-1], zero[1:]):
        if j > i + 1:
            out.append((tt[i : j + 1].copy(), aa[i : j + 1].copy()))
    return out


def _components(pulse: tuple[np.ndarray, np.ndarray]):
    """The rising and falling components of a pulse (each held at the peak after its end)
    and the window of each edge's ramp ``(start, end)`` [s]."""
    t, a = pulse
    peak = np.max(np.abs(a))
    top = np.nonzero(np.abs(a) >= peak * (1 - 1e-12))[0]
    cut = 0.5 * (t[top[0]] + t[top[-1]])
    ap = float(a[top[0]])
    keep_r = t <= cut
    tr = np.append(t[keep_r], cut)
    ar = np.append(a[keep_r], ap)
    keep_f = t >= cut
    tf = np.insert(t[keep_f], 0, cut)
    af = ap - np.insert(a[keep_f], 0, ap)
    rise = (float(t[0]), float(t[top[0]]))
    fall = (float(t[top[-1]]), float(t[-1]))
    return (tr, ar, rise), (tf, af, fall)


def _assemble(terms) -> Profile:
    """The sum of shifted, weighted components ``(t, a, shift, weight)`` as a profile."""
    knots = np.unique(np.concatenate([[0.0]] + [t + s for t, _, s, _ in terms]))
    right = sum(w * _value(t + s, a, knots, "right") for t, a, s, w in terms)
    left = sum(w * _value(t + s, a, knots, "left") for t, a, s, w in terms)
    scale = max(float(np.max(np.abs(right))), 1e-300)
    right[np.abs(right) <= 1e-12 * scale] = 0.0
    left[np.abs(left) <= 1e-12 * scale] = 0.0
    steps = np.nonzero(np.abs(left - right) > 1e-12 * scale)[0]
    t = np.insert(knots, steps, knots[steps])
    acc = np.insert(right, steps, left[steps])
    return Profile(t, acc)


def _shaped_terms(comp, shaper: Shaper, delay: float, sign: float):
    t, a, _ = comp
    return [(t, a, delay + ti, sign * ai) for ti, ai in zip(shaper.times_s, shaper.amplitudes)]


def _mean(shaper: Shaper) -> float:
    return float(shaper.amplitudes @ shaper.times_s)


def scheduled_profile(
    unshaped: Profile,
    designer: Callable[[float], Shaper],
    *,
    passes: int = 3,
) -> ScheduledMove:
    """Shape every edge of ``unshaped`` on the modes at the time it is shaped (module doc).

    Args:
        unshaped: The rest-to-rest profile.
        designer: ``t -> Shaper``: the shaper designed on the modes at the arm's pose at time
            ``t`` [s] (the same designer for every edge).
        passes: Fixed-point passes over the edges' times.

    Raises:
        ArgumentError: a profile with no acceleration pulse, or whose last pulse has no
            velocity change (its distance cannot be kept by a shift).
    """
    parts = [_components(p) for p in pulses(unshaped)]
    if not parts:
        raise ArgumentError("the profile has no acceleration pulse", field="profile")
    v_end, x_end = unshaped.integrals()
    distance = float(x_end[-1])
    t_last, a_last = pulses(unshaped)[-1]
    dv_last = float(np.sum(np.diff(t_last) * (a_last[1:] + a_last[:-1]) / 2))
    if abs(dv_last) <= 1e-9 * max(float(np.max(np.abs(v_end))), 1e-300):
        raise ArgumentError(
            "the last pulse changes no velocity: cannot keep the distance", field="profile"
        )
    shift = 0.0
    edge_t = [0.5 * (c[2][0] + c[2][1]) for pair in parts for c in pair]
    shapers: list[Shaper] = []
    design_t = edge_t
    for _ in range(max(1, passes)):
        design_t = edge_t
        shapers = [designer(t) for t in design_t]
        terms, new_t = [], []
        for j, (rise, fall) in enumerate(parts):
            s_r, s_f = shapers[2 * j], shapers[2 * j + 1]
            base = shift if j == len(parts) - 1 else 0.0
            d_f = base + _mean(s_r) - _mean(s_f)
            terms += _shaped_terms(rise, s_r, base, 1.0)
            terms += _shaped_terms(fall, s_f, d_f, -1.0)
            new_t += [
                base + 0.5 * (rise[2][0] + rise[2][1] + s_r.duration),
                d_f + 0.5 * (fall[2][0] + fall[2][1] + s_f.duration),
            ]
        prof = _assemble(terms)
        x = float(prof.integrals()[1][-1])
        shift += (x - distance) / dv_last
        edge_t = new_t
    terms = []
    for j, (rise, fall) in enumerate(parts):
        s_r, s_f = shapers[2 * j], shapers[2 * j + 1]
        base = shift if j == len(parts) - 1 else 0.0
        terms += _shaped_terms(rise, s_r, base, 1.0)
        terms += _shaped_terms(fall, s_f, base + _mean(s_r) - _mean(s_f), -1.0)
    prof = _assemble(terms)
    warnings = []
    peak_u = float(np.max(np.abs(unshaped.acceleration)))
    if float(np.max(np.abs(prof.acceleration))) > peak_u * (1 + 1e-9):
        warnings.append(
            "the scheduled profile's acceleration exceeds the unshaped one's peak "
            f"({float(np.max(np.abs(prof.acceleration))):.4g} > {peak_u:.4g})"
        )
    return ScheduledMove(prof, tuple(shapers), tuple(float(t) for t in design_t), tuple(warnings))


def _residual(sim, end: float, minus=None) -> np.ndarray:
    """Peak |tool deviation from its rest path| after ``end`` (ee_x, ee_y, ee_z) [m]; with
    ``minus`` (a simulation on the same times) the peak of the difference of the two."""
    after = sim.time_s > end
    dev = sim.tool_deviation if minus is None else sim.tool_deviation - minus.tool_deviation
    return np.abs(dev[:, after]).max(axis=1)


def _settle(sim, end: float, tolerance: float) -> float | None:
    """Time after ``end`` until the deviation's norm stays within ``tolerance`` [s] (None if
    it is still outside at the last sample)."""
    after = sim.time_s > end
    t, norm = sim.time_s[after], np.linalg.norm(sim.tool_deviation[:, after], axis=0)
    out = np.nonzero(norm > tolerance)[0]
    if out.size == 0:
        return 0.0
    if out[-1] == t.size - 1:
        return None
    return float(t[out[-1] + 1] - end)


def compare_drives(
    spec,
    q_start,
    q_end,
    axis: str,
    unshaped: Profile,
    shaper: str = "zvd",
    *,
    arm_duration_s: float | None = None,
    tail_s: float = 1.0,
    step_s: float = 1e-3,
    tolerance: float = 1e-4,
) -> dict:
    """The scheduled, fixed (tuned at the start pose) and unshaped drives with the arm moving
    from ``q_start`` to ``q_end``, in the nonlinear simulator, and the arm moving alone.

    The residual of each is the peak |deviation of the tool from its rest path| (the tool of
    the reference configuration, joints exactly on the path, in the platform's frame) after
    both its own profile and the arm's motion end (each drive from its own end, as
    :func:`~platvib.apps.move.plan_move` measures a move: the unshaped drive is not measured
    from a shaped one's later end), sampled every ``step_s`` until ``tail_s`` after the
    last drive ends; its drive residual the same peak of the deviation minus the arm-alone
    run's (the vibration the platform's motion causes, which is what a platform shaper acts
    on: see docs/conventions.md, "Platform motion"). The arm-alone residual is after the
    arm's motion ends.

    Args:
        spec: The model.
        q_start: Start pose [rad or m], one value per joint.
        q_end: End pose.
        axis: ``x``, ``y`` or ``yaw``.
        unshaped: The unshaped rest-to-rest profile.
        shaper: A designer name of :data:`~platvib.apps.move.shapers.DESIGNERS`.
        arm_duration_s: Time of the arm's C2 (quintic) motion from 0 [s] (default: the
            unshaped move's duration).
        tail_s: Time simulated after the last move ends [s].
        step_s: Output sample step [s].
        tolerance: Settle tolerance of the deviation's norm [m].

    Returns:
        ``{"scheduled", "fixed", "unshaped"}``: each ``{"residual", "drive_residual",
        "settle_time_s", "move_time_s", "end_s", "profile"}``; ``"arm_only"`` (the platform still):
        ``{"residual"}``; the scheduled shapers and their design times, the fixed shaper,
        ``end_s`` (when the last drive and the arm's motion have ended) and warnings.

    Long because of its documented arguments and result and the three drives it runs side
    by side (each two lines); the work is in the simulator and the shapers.
    """
    from platvib.analysis.linear import linearize
    from platvib.apps.move.plan import shaped_modes, system_for
    from platvib.apps.move.profiles import shaped
    from platvib.apps.move.shapers import design
    from platvib.apps.simulate.drive import simulate_drive
    from platvib.apps.simulate.moving import JointTrajectory

    q_start = [float(v) for v in q_start]
    dur = unshaped.duration if arm_duration_s is None else float(arm_duration_s)
    traj = JointTrajectory(tuple(q_start), tuple(float(v) for v in q_end), dur)
    cache: dict[float, Shaper] = {}

    def modes_at(t: float):
        q = traj(t)[0][0]
        return shaped_modes(system_for(linearize(spec, list(q)), axis), unshaped)

    def designer(t: float) -> Shaper:
        key = round(float(t), 9)
        if key not in cache:
            cache[key] = design(shaper, modes_at(t))
        return cache[key]

    lin0 = linearize(spec, q_start)
    fixed = designer(0.0)
    sched = scheduled_profile(unshaped, designer)
    profiles = {
        "scheduled": sched.profile,
        "fixed": shaped(unshaped, fixed.times_s, fixed.amplitudes),
        "unshaped": unshaped,
    }
    end = max(max(p.duration for p in profiles.values()), dur)
    t = np.arange(0.0, end + tail_s, step_s)
    still = Profile(np.array([0.0, end]), np.zeros(2))
    arm_only = simulate_drive(lin0, axis, still, t, trajectory=traj)
    out = {}
    for label, prof in profiles.items():
        sim = simulate_drive(lin0, axis, prof, t, trajectory=traj)
        own = max(prof.duration, dur)  # this drive's end: its residual is after it
        out[label] = {
            "residual": _residual(sim, own),
            "drive_residual": _residual(sim, own, minus=arm_only),
            "settle_time_s": _settle(sim, own, tolerance),
            "move_time_s": prof.duration,
            "end_s": own,
            "profile": prof,
        }
    out["arm_only"] = {"residual": _residual(arm_only, dur)}
    out["scheduled"]["shapers"] = sched.shapers
    out["scheduled"]["edge_times_s"] = sched.edge_times_s
    out["fixed"]["shaper"] = fixed
    out["warnings"] = list(sched.warnings)
    out["end_s"] = end
    return out
