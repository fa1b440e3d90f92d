"""Benchmark of ``platvib move``: acceptance over random poses, shapers compared, speed.

Acceptance (issue 21): at every sampled pose the shaped residual is at most 5 % of the
unshaped one, still with every natural frequency off by +-20 % (9 factors 0.8 ... 1.2), and
the added move time at most 1.5 periods of the lowest mode shaped. Shapers compared at the
same robustness: added move time and worst ratio; ruckig's jerk-limited move of the shaped
move's duration: its residual. Speed: a shaper design plus its residual at one pose, and
1,000 poses, against the obvious alternative (solve_ivp of the same move) in the same run.

Speed is CPU time (the machine is shared), printed against the issue's targets (5 ms, 2 s)
and, with ``--baseline DIR`` (a checkout of the code before, e.g. ``git archive``), as
ratios to the same figures measured on it in the same run (each code in fresh processes,
the two alternated twice, each figure the lesser of its two runs). ``auto`` over many poses
is measured pose by pose (``plan_move``) and, where the code has it, stacked
(``auto_at_poses``, the sweep's path).

Run: ``python scripts/bench_move.py [--poses N] [--model paper] [--speed-only]
[--baseline DIR]``.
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


#: The issue's speed targets [s]: a shaper design plus its residual at one pose; 1,000 poses.
ONE_POSE_TARGET_S = 5e-3
POSES_TARGET_S = 2.0


def _cpu(fn, reps: int) -> float:
    """Median CPU time of ``fn()`` over ``reps`` runs [s] (CPU time: the machine is shared)."""
    out = []
    for _ in range(reps):
        t0 = time.process_time()
        fn()
        out.append(time.process_time() - t0)
    return float(np.median(out))


def speed_figures(
    spec, poses, n_poses: int = 1000, auto_sample: int = 64, stacked_sample: int = 64
) -> dict:
    """CPU times [s] of the speed figures, through the API that the code before this
    benchmark's speed-up also has (so ``--baseline`` runs the same function on it)."""
    base = rest_to_rest(**MOVE)
    lins = [linearize(spec, q) for q in poses[:5]]

    def one(lin, name):
        system = system_for(lin, "x")
        end = system.end_state(base)
        s = design(name, shaped_modes(system, base))
        system.shaped_decay(end, s.times_s, s.amplitudes).peaks()

    def auto(lin):
        plan_move(lin, "x", **MOVE, shaper="auto", tolerance=1e-12, compare_jerk_limited=False)

    out = {}
    for name in ("zvd", "ei", "opt"):
        one(lins[0], name)  # warm (imports)
        out[f"one pose: {name} design + its residual"] = float(
            np.median([_cpu(lambda lin=lin, name=name: one(lin, name), 3) for lin in lins])
        )
    auto(lins[0])
    out["one pose: auto (every check, residual, settle times)"] = float(
        np.median([_cpu(lambda lin=lin: auto(lin), 3) for lin in lins])
    )
    qs = _poses(spec, n_poses, seed=7)

    def many_ei():
        for q in qs:
            one(linearize(spec, q), "ei")

    loop_key = f"{n_poses} poses: linearise, B, EI design, its residual, pose by pose"
    out[loop_key] = _cpu(many_ei, 1)
    residuals_at_poses = _many_pose_path("residuals_at_poses")
    if residuals_at_poses is not None:

        def stacked():
            lins_q = [linearize(spec, q) for q in qs]
            residuals_at_poses(lins_q, "x", **MOVE, shaper="ei")

        out[f"{n_poses} poses: the same stacked (residuals_at_poses)"] = _cpu(stacked, 1)
    sample = qs[:auto_sample]

    def many_auto():
        for q in sample:
            auto(linearize(spec, q))

    out[f"{n_poses} poses: auto (from {auto_sample}, scaled)"] = (
        _cpu(many_auto, 1) * n_poses / auto_sample
    )
    auto_at_poses = _many_pose_path("auto_at_poses")
    if auto_at_poses is not None:
        wide = qs[:stacked_sample]

        def stacked_auto():
            lins_q = [linearize(spec, q) for q in wide]
            auto_at_poses(lins_q, "x", **MOVE, tolerance=1e-12)

        out[f"{n_poses} poses: auto stacked (auto_at_poses, from {stacked_sample}, scaled)"] = (
            _cpu(stacked_auto, 1) * n_poses / stacked_sample
        )
    return out


def _many_pose_path(name: str):
    """The many-pose function ``name`` of the code being measured: in apps/move/stacked.py,
    in plan.py before its split, or None (the code before: pose by pose only)."""
    import importlib

    for module in ("platvib.apps.move.stacked", "platvib.apps.move.plan"):
        try:
            return getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError):
            continue
    return None


def speed(spec, poses, baseline: str | None = None) -> None:
    """Print the speed figures against the targets, and against ``baseline`` (a checkout of
    the code before, run in a subprocess on the same poses) as ratios."""
    import json
    import os
    import subprocess
    import sys

    from scipy.integrate import solve_ivp

    import platvib

    def figures_of(path: str) -> dict:  # in a fresh process, the code at path
        env = dict(os.environ, PYTHONPATH=path)
        argv = [sys.executable, __file__, "--speed-json", "--model", spec.name]
        done = subprocess.run(argv, env=env, capture_output=True, text=True, check=True)
        return json.loads(done.stdout.strip().splitlines()[-1])

    def least(a: dict, b: dict) -> dict:
        return {k: min(v, b.get(k, v)) for k, v in a.items()}

    theirs = None
    if baseline:  # both in fresh processes, alternated, each figure the lesser of two runs
        here = os.path.dirname(os.path.dirname(os.path.abspath(platvib.__file__)))
        theirs, mine = figures_of(baseline), figures_of(here)
        theirs, mine = least(theirs, figures_of(baseline)), least(mine, figures_of(here))
    else:
        mine = speed_figures(spec, poses)
    print("speed (CPU time, median; targets of issue 21):")
    for key, value in mine.items():
        target = POSES_TARGET_S if key.startswith("1000") else ONE_POSE_TARGET_S
        verdict = "meets" if value <= target else "misses"
        line = f"  {key}: {value * 1e3:.1f} ms ({verdict} {target * 1e3:g} ms)"
        before = theirs.get(key) if theirs else None
        if theirs and "stacked" in key and before is None:  # the code before: pose by pose
            loop = "pose by pose" if "EI" in key or "residuals_at_poses" in key else "scaled)"
            before = next(
                (v for k, v in theirs.items() if k.endswith(loop) and "stacked" not in k), None
            )
        if before is not None:
            line += f"; before {before * 1e3:.1f} ms: {before / value:.1f}x faster"
        if "auto stacked" in key:  # against this code's own pose-by-pose auto, same run
            loop = next(v for k, v in mine.items() if "auto (from" in k)
            line += f"; {loop / value:.1f}x this run's auto pose by pose"
        print(line)
    # the obvious alternative: solve_ivp of the shaped move and a 2 s tail
    lin = linearize(spec, poses[0])
    base = rest_to_rest(**MOVE)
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

    ivp = _cpu(
        lambda: solve_ivp(
            rhs, (0, prof.duration + 2.0), np.zeros(2 * n), rtol=1e-8, atol=1e-12, max_step=1e-3
        ),
        1,
    )
    modal = _cpu(lambda: system.decay(prof).peaks(), 5)
    print(
        f"  residual of one move: exact modal {modal * 1e3:.2f} ms, solve_ivp (rtol 1e-8) "
        f"{ivp * 1e3:.1f} ms: {ivp / modal:.0f}x"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--poses", type=int, default=30)
    parser.add_argument("--model", default="paper")
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--axis", default="x", choices=("x", "y", "yaw"))
    parser.add_argument(
        "--baseline",
        help="a checkout of platvib before the speed-up (its parent directory of platvib/): "
        "its speed figures on the same poses, and the ratios",
    )
    parser.add_argument("--speed-only", action="store_true")
    parser.add_argument("--speed-json", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    AXIS[0] = args.axis
    spec = load_model(args.model)
    poses = _poses(spec, args.poses)
    if args.speed_json:  # the baseline's figures, for --baseline
        import json

        print(json.dumps(speed_figures(spec, poses)))
        return
    if args.speed_only:
        speed(spec, poses, args.baseline)
        return
    acceptance(spec, poses)
    compare(spec, poses[: min(10, len(poses))])
    if not args.skip_speed:
        speed(spec, poses, args.baseline)


if __name__ == "__main__":
    main()
