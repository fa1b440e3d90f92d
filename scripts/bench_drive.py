"""Benchmark: a 10 s nonlinear drive with the arm moving (issue 21: under 5 s).

The drive: the built-in ``paper`` model, the platform 3 m along x rest to rest (0.6 m/s,
1 m/s^2: 5.6 s) while the arm moves from ``home`` to ``folded`` along the C2 quintic over the
move's time, then 4.4 s at rest: 10 s simulated, the tool's deviation every 1 ms.

Two integrations of the same equations (:func:`platvib.apps.simulate.drive.simulate_drive`):
``etd``, the exponential Runge-Kutta scheme on the linearisation along the reference (the
default), against the plain alternative, ``solve_ivp`` BDF with the linear model's Jacobian
(the simulator's previous path, rtol 1e-6, atol 1e-10), timed in the same run (CPU time,
``time.process_time``: the machine is shared). Printed: both times, their ratio, the ETD time
against the 5 s target, and the largest difference of the tool deviation between the two
relative to its peak.

    python scripts/bench_drive.py [--seconds 10] [--old-seconds S] [--repeat 3] [--reference]

``--old-seconds S`` times the old path on the first S seconds only and scales its time to
the full drive (linear in the simulated time; printed as an extrapolation), for a quick run.
``--reference`` adds the accuracy check against ``solve_ivp`` DOP853 at rtol 1e-9, atol
1e-15 over the whole drive (about 1.5 min CPU).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _setup(seconds: float):
    from platvib.analysis.linear import linearize
    from platvib.apps.move.profiles import rest_to_rest
    from platvib.apps.simulate.moving import JointTrajectory
    from platvib.model.spec import load_model

    spec = load_model("paper")
    q0, q1 = spec.configurations["home"], spec.configurations["folded"]
    lin = linearize(spec, list(q0))
    prof = rest_to_rest(3.0, 0.6, 1.0)
    traj = JointTrajectory(q0, q1, prof.duration)
    t = np.arange(0.0, seconds + 5e-4, 1e-3)
    return lin, prof, traj, t


def _timed(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        start = time.process_time()
        out = fn()
        best = min(best, time.process_time() - start)
    return best, out


def main() -> None:
    """Time the two integrations and print the figures."""
    from platvib.apps.simulate.drive import simulate_drive

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--old-seconds", type=float, default=None)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--reference", action="store_true")
    args = parser.parse_args()
    lin, prof, traj, t = _setup(args.seconds)
    simulate_drive(lin, "x", prof, t[:20], trajectory=traj)  # imports, first calls
    new_s, new = _timed(lambda: simulate_drive(lin, "x", prof, t, trajectory=traj), args.repeat)
    t_old = t if args.old_seconds is None else t[t <= args.old_seconds + 1e-12]
    old_s, old = _timed(
        lambda: simulate_drive(
            lin, "x", prof, t_old, trajectory=traj, method="BDF", rtol=1e-6, atol=1e-10
        ),
        1,
    )
    scale = t[-1] / t_old[-1]
    peak = np.abs(new.tool_deviation[:, : t_old.size]).max()
    diff = np.abs(new.tool_deviation[:, : t_old.size] - old.tool_deviation).max() / peak
    print(f"drive: {t[-1]:.1f} s simulated, arm home -> folded over {traj.duration_s:.2f} s")
    print(f"etd:       {new_s:8.3f} s CPU  {new.stats}")
    note = "" if scale == 1 else f" (measured {old_s:.2f} s over {t_old[-1]:.2f} s, scaled)"
    print(f"solve_ivp: {old_s * scale:8.3f} s CPU  BDF{note}  {old.stats}")
    print(f"ratio solve_ivp / etd: {old_s * scale / new_s:.1f}")
    if abs(t[-1] - 10.0) < 1e-9:
        verdict = "met" if new_s < 5.0 else "NOT met"
        print(f"target: 10 s drive under 5 s: etd {new_s:.2f} s ({verdict})")
    else:
        print("target (10 s drive under 5 s): run with --seconds 10")
    print(f"max |tool deviation difference| / peak (over {t_old[-1]:.2f} s): {diff:.2e}")
    if args.reference:
        ref = simulate_drive(
            lin, "x", prof, t, trajectory=traj, method="DOP853", rtol=1e-9, atol=1e-15
        ).tool_deviation
        err = np.abs(new.tool_deviation - ref).max() / np.abs(ref).max()
        print(f"etd against DOP853 rtol 1e-9: max |difference| / peak {err:.2e}")


if __name__ == "__main__":
    main()
