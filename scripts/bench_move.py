"""Benchmark of ``platvib move``: acceptance over random poses, shapers compared, speed.

Acceptance (issue 21): at every sampled pose the shaped residual is at most 5 % of the
unshaped one, still with every natural frequency off by +-20 % (9 factors 0.8 ... 1.2), and
the added move time at most 1.5 periods of the lowest mode shaped. Shapers compared at the
same robustness: added move time and worst ratio; ruckig's jerk-limited move of the shaped
move's duration: its residual. Speed: a shaper design plus its residual at one pose, and
1,000 poses, against the obvious alternative (solve_ivp of the same move) in the same run.

Run: ``python scripts/bench_move.py [--poses N] [--model paper]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from platvib.analysis.linear import linearize
from platvib.apps.move.plan import (
    plan_move,
    robust_ratios,
    shaped_modes,
    system_for,
)
from platvib.apps.move.profiles import rest_to_rest, shaped
from platvib.apps.move.shapers import design
from platvib.model.spec import load_model

MOVE = dict(distance=1.0, vmax=0.8, amax=2.0)
AXIS = ["x"]


def _poses(spec, n, seed=1):
    rng = np.random.default_rng(seed)
    lo = np.array([spec.joint_range(j)[0] for j in spec.joint_names])
    hi = np.array([spec.joint_range(j)[1] for j in spec.joint_names])
    return [rng.uniform(lo, hi) for _ in range(n)]


def independent_worst(r, draws: int = 20, seed: int = 3) -> float:
    """Worst shaped/unshaped residual with each mode's frequency off by its own factor in
    [0.8, 1.2] (modal coordinates: lambda_j -> s_j lambda_j, beta_j -> beta_j / s_j)."""
    from platvib.apps.move.response import Decay, ModalSystem

    rng = np.random.default_rng(seed)
    lam = r.system.eigenvalues
    pair = np.round(np.abs(lam), 6)  # conjugates share a factor
    keys = np.unique(pair)
    worst = 0.0
    for _ in range(draws):
        factor = dict(zip(keys, rng.uniform(0.8, 1.2, keys.size)))
        s = np.array([factor[p] for p in pair])
        sys_s = ModalSystem(lam * s, r.system.beta / s, r.system.G)
        end = sys_s.end_state(r.unshaped)
        u = Decay(sys_s.eigenvalues, sys_s.G * end[None, :]).peaks(refine=False).max()
        sh = sys_s.shaped_decay(end, r.shaper.times_s, r.shaper.amplitudes)
        worst = max(worst, float(sh.peaks(refine=False).max() / u))
    return worst


def acceptance(spec, poses) -> None:
    ratios, added, names, jerk_ratio, indep = [], [], [], [], []
    fails = 0
    for q in poses:
        lin = linearize(spec, q)
        r = plan_move(lin, AXIS[0], **MOVE, shaper="auto", tolerance=1e-12)
        indep.append(independent_worst(r))
        worst = max(r.robustness["ratios"])
        low = min(m.frequency_hz for m in r.modes)
        ratios.append(worst)
        added.append((r.move_time_s - r.unshaped.duration) * low)
        names.append(r.shaper.name if r.shaper else "none")
        if r.jerk_limited:
            jl = max(r.jerk_limited["residual"].values())
            jerk_ratio.append(jl / float(np.max(r.unshaped_residual)))
        fails += (worst > 0.05) or (added[-1] > 1.5)
    ratios, added = np.array(ratios), np.array(added)
    print(f"acceptance over {len(poses)} poses of {spec.name} ({AXIS[0]} move {MOVE}):")
    print(
        "  worst shaped/unshaped residual over 0.8..1.2 x every frequency: "
        f"max {ratios.max():.2%}, "
        f"median {np.median(ratios):.2%}"
    )
    print(
        f"  added move time in periods of the lowest shaped mode: max {added.max():.3f}, "
        f"median {np.median(added):.3f}"
    )
    print(f"  poses failing either limit: {fails} of {len(poses)}")
    print(
        "  each mode off by its own factor in 0.8..1.2 (20 draws per pose): worst ratio "
        f"max {max(indep):.2%}, median {np.median(indep):.2%}"
    )
    print(f"  shapers chosen: { {n: names.count(n) for n in sorted(set(names))} }")
    if jerk_ratio:
        jr = np.array(jerk_ratio)
        print(
            f"  ruckig jerk-limited move of the same duration: residual / unshaped: median "
            f"{np.median(jr):.2%}, max {jr.max():.2%}"
        )


def compare(spec, poses) -> None:
    print(
        "shapers at robustness 0.2 (mean over poses): added time [periods of lowest], worst ratio"
    )
    rows = {n: ([], []) for n in ("zv", "zvd", "ei", "ei2", "opt")}
    for q in poses:
        lin = linearize(spec, q)
        system = system_for(lin, "x")
        base = rest_to_rest(**MOVE)
        modes = shaped_modes(system, base)
        low = min(m.frequency_hz for m in modes)
        factors = np.linspace(0.8, 1.2, 9)
        for name, (t_add, worst) in rows.items():
            s = design(name, modes, robustness=0.2)
            s_r, u_r = robust_ratios(system, base, s, factors)
            t_add.append(s.duration * low)
            worst.append(float(np.max(s_r / u_r)))
    for name, (t_add, worst) in rows.items():
        print(
            f"  {name:>4}: {np.mean(t_add):6.3f} periods, worst ratio mean {np.mean(worst):7.2%} "
            f"max {np.max(worst):7.2%}"
        )


def speed(spec, poses) -> None:
    from scipy.integrate import solve_ivp

    lin = linearize(spec, poses[0])
    base = rest_to_rest(**MOVE)
    for name in ("zvd", "ei", "opt"):
        design(name, shaped_modes(system_for(lin, "x"), base))  # warm (imports)
        reps = 20 if name != "opt" else 3
        t0 = time.perf_counter()
        for _ in range(reps):
            system = system_for(lin, "x")
            end = system.end_state(base)
            s = design(name, shaped_modes(system, base))
            system.shaped_decay(end, s.times_s, s.amplitudes).peaks()
        per = (time.perf_counter() - t0) / reps
        print(f"speed: {name} design + exact residual at one pose: {per * 1e3:.2f} ms")
    times = []
    for q in poses[:5]:
        lin_q = linearize(spec, q)
        t0 = time.perf_counter()
        plan_move(lin_q, "x", **MOVE, shaper="auto", tolerance=1e-12, compare_jerk_limited=False)
        times.append(time.perf_counter() - t0)
    print(
        f"speed: auto (design every candidate, check in order of duration, exact residual and "
        f"settle time) at one pose: median {np.median(times) * 1e3:.0f} ms, "
        f"max {np.max(times) * 1e3:.0f} ms over {len(times)} poses"
    )
    # the obvious alternative: solve_ivp of the shaped move and a 2 s tail
    system = system_for(lin, "x")
    s = design("ei", shaped_modes(system, base))
    prof = shaped(base, s.times_s, s.amplitudes)
    from platvib.analysis.platform_input import platform_input_matrix

    b = platform_input_matrix(lin)[:, 0]
    minv = np.linalg.inv(lin.M)
    n = lin.n

    def rhs(t, x):
        u = np.interp(t, prof.time_s, prof.acceleration)
        return np.concatenate([x[n:], minv @ (-lin.C @ x[n:] - lin.K @ x[:n] - b * u)])

    t0 = time.perf_counter()
    solve_ivp(rhs, (0, prof.duration + 2.0), np.zeros(2 * n), rtol=1e-8, atol=1e-12, max_step=1e-3)
    ivp = time.perf_counter() - t0
    t0 = time.perf_counter()
    system.decay(prof).peaks()
    mine = time.perf_counter() - t0
    print(
        f"speed: residual of one move: exact modal {mine * 1e3:.2f} ms, solve_ivp (rtol 1e-8) "
        f"{ivp * 1e3:.1f} ms: {ivp / mine:.0f}x"
    )
    qs = _poses(spec, 1000, seed=7)
    t0 = time.perf_counter()
    for q in qs:
        lin = linearize(spec, q)
        system = system_for(lin, "x")
        end = system.end_state(base)
        s = design("ei", shaped_modes(system, base))
        system.shaped_decay(end, s.times_s, s.amplitudes).peaks(refine=False)
    print(
        f"speed: 1000 poses (linearise, B, EI design, sampled residual): "
        f"{time.perf_counter() - t0:.2f} s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--poses", type=int, default=30)
    parser.add_argument("--model", default="paper")
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--axis", default="x", choices=("x", "y", "yaw"))
    args = parser.parse_args()
    AXIS[0] = args.axis
    spec = load_model(args.model)
    poses = _poses(spec, args.poses)
    acceptance(spec, poses)
    compare(spec, poses[: min(10, len(poses))])
    if not args.skip_speed:
        speed(spec, poses)


if __name__ == "__main__":
    main()
