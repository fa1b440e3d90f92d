#!/usr/bin/env python
"""Benchmark of the core: figures and ratios measured side by side.

1. Modes at one configuration, in-process: :func:`platvib.analysis.modes.modes` (natural
   frequencies, shapes, damped eigenvalues, participation) against the reference path
   of the same module (Cholesky + inverse + eigh + eigvals: what modes() did before) and
   against the obvious scipy calls (``scipy.linalg.eigh(K, M)`` + ``scipy.linalg.eigvals``
   of the first-order matrix); and the time of :func:`platvib.analysis.linear.linearize`.
   Target: under 100 us for the 7-DOF (rigid) model. Then the single-configuration figure
   of issue 23, ``linearize(spec, q)`` + ``modes(lin)`` at changing poses, in us, against
   the obvious alternative on the same linear models: ``scipy.linalg.eigh(K, M)`` +
   ``scipy.linalg.eig`` of the full first-order form (``statespace.first_order``).
2. A 1000-point frequency response: :func:`platvib.analysis.frf.frf` against python-control's
   ``frequency_response`` of ``LinearModel.to_control()`` on the same system.
   Target: at least 10x faster.
3. Peak refinement of 100 configurations: :func:`platvib.analysis.peaks.refine_peaks`
   (vectorised parabolic search) against ``scipy.optimize.minimize_scalar`` (bounded Brent)
   per candidate on the same exact response: the gain that keeps the rewrite.
4. ``platvib modes --json`` as a whole process (subprocess, several repeats, min and
   median). Target: under 1.5 s.

The candidates of each comparison run interleaved, round after round (short rounds,
about a millisecond for modes), and each figure is the best round (the least disturbed
by other processes) beside the median; the load average is printed with the figures,
since the machine may be shared. Under load the best rounds of the longer calls
(python-control's 20 ms) are more often preempted than ours, which favours us: read the
median ratio too.

Usage: ``python scripts/bench_core.py [--rounds N] [--cli-repeats N]``
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time
import timeit
from pathlib import Path

import numpy as np


def best_of(
    funcs: dict, number: int, rounds: int, timer=time.perf_counter
) -> dict[str, tuple[float, float]]:
    """(best, median) seconds per call of each function, measured interleaved (wall clock,
    or ``timer=time.process_time`` for CPU time)."""
    samples: dict[str, list[float]] = {name: [] for name in funcs}
    for _ in range(rounds):
        for name, func in funcs.items():
            samples[name].append(timeit.timeit(func, number=number, timer=timer) / number)
    return {name: (min(s), statistics.median(s)) for name, s in samples.items()}


def _us(seconds: float) -> str:
    return f"{seconds * 1e6:9.1f} us"


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:9.2f} ms"


def bench_modes(rounds: int) -> None:
    import scipy.linalg

    from platvib.analysis import modes as m
    from platvib.analysis.linear import linearize
    from platvib.model.spec import load_model

    spec = load_model("paper")

    def reference(lin):
        reduced = m._reduce(lin)
        omega, phi = m.undamped(lin, reduced)
        lam = m.damped_eigenvalues(lin, reduced)
        free = [lin.dof_names.index(n) for n in lin.free_names]
        return omega, phi, lam, phi.T @ lin.M_full[free, 0]

    def with_scipy(lin):
        w2, phi = scipy.linalg.eigh(lin.K, lin.M)
        n = lin.n
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -np.linalg.solve(lin.M, lin.K)
        a[n:, n:] = -np.linalg.solve(lin.M, lin.C)
        return np.sqrt(w2), phi, scipy.linalg.eigvals(a)

    print("1. modes at one configuration (natural + damped), in-process")
    for label, kwargs in [("7-DOF rigid (Table I)", {"rigid": True}), ("8-DOF isolated", {})]:
        lin = linearize(spec, **kwargs)
        result = m.modes(lin)
        ref = reference(lin)
        agree = max(
            np.abs(result.omega / ref[0] - 1).max(),
            np.abs(result.eigenvalues / ref[2] - 1).max(),
        )
        times = best_of(
            {
                "modes()": lambda lin=lin: m.modes(lin),
                "reference path": lambda lin=lin: reference(lin),
                "scipy eigh + eigvals": lambda lin=lin: with_scipy(lin),
                "linearize()": lambda kw=kwargs: linearize(spec, **kw),
            },
            number=20,
            rounds=10 * rounds,
        )
        ours = times["modes()"][0]
        print(f"  {label}: {lin.n} free DOFs, results agree with the reference to {agree:.1e}")
        for name, (best, median) in times.items():
            ratio = "" if name == "modes()" else f"   ({best / ours:5.2f}x modes())"
            print(f"    {name:22s} best {_us(best)}  median {_us(median)}{ratio}")
        verdict = "MET" if ours < 100e-6 else "NOT MET"
        print(f"    target modes() < 100 us: {verdict} ({ours * 1e6:.1f} us)")
    bench_single(spec, rounds)


def bench_single(spec, rounds: int) -> None:
    """``linearize`` + ``modes`` at changing poses (a new configuration per call, as a
    sweep or an interactive session asks) against ``linearize`` + the obvious scipy calls."""
    import scipy.linalg

    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes
    from platvib.analysis.statespace import first_order

    rng = np.random.default_rng(23)
    poses = [tuple(p) for p in rng.uniform(-1.0, 1.0, (20, len(spec.joint_names)))]

    def obvious(lin):
        w2, phi = scipy.linalg.eigh(lin.K, lin.M)
        lam, vec = scipy.linalg.eig(first_order(lin.M, lin.C, lin.K))
        return np.sqrt(w2), phi, lam, vec

    print("  linearize + modes at one configuration (20 poses per round, CPU time)")
    for label, kwargs in [("7-DOF rigid", {"rigid": True}), ("8-DOF isolated", {})]:
        for q in poses[:3]:
            modes(linearize(spec, q, **kwargs))

        def run_ours(kw=kwargs):
            for q in poses:  # what the alternative computes read (modes leaves it to first read)
                r = modes(linearize(spec, q, **kw))
                _ = (r.omega, r.shapes, r.eigenvalues, r.damping_ratios)

        def run_alternative(kw=kwargs):
            for q in poses:
                obvious(linearize(spec, q, **kw))

        times = best_of(
            {"linearize + modes": run_ours, "linearize + scipy eigh + eig": run_alternative},
            number=1,
            rounds=5 * rounds,
            timer=time.process_time,  # CPU time: the machine may be shared
        )
        ours, theirs = times["linearize + modes"], times["linearize + scipy eigh + eig"]
        n = len(poses)
        print(
            f"  {label}: linearize + modes best {_us(ours[0] / n)}  median {_us(ours[1] / n)}"
            f";  + scipy eigh + eig best {_us(theirs[0] / n)}"
            f"  ({theirs[0] / ours[0]:4.2f}x best, {theirs[1] / ours[1]:4.2f}x median)"
        )


#: The figures of ``--single --baseline``: (key, label, variant keywords).
_SINGLE_CASES = [
    ("both", "linearize + modes", None),
    ("read", "+ read all fields", None),
    ("linearize", "linearize", None),
    ("modes", "modes", None),
]


def single_worker() -> int:
    """One process's side of ``--single --baseline``: with ``platvib`` from its PYTHONPATH,
    read a figure key and a variant per line of stdin, time one round of it (20 poses, CPU
    time, each pose's call once) and print the seconds per call."""
    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes
    from platvib.model.spec import load_model

    spec = load_model("paper")
    rng = np.random.default_rng(23)
    poses = [tuple(p) for p in rng.uniform(-1.0, 1.0, (20, len(spec.joint_names)))]
    kwargs = {"rigid": {"rigid": True}, "isolated": {}}
    lins = {v: [linearize(spec, q, **kw) for q in poses] for v, kw in kwargs.items()}

    def both(kw):
        for q in poses:
            modes(linearize(spec, q, **kw))

    def read(kw):  # every field of the result read once (fields left to first access too)
        for q in poses:
            r = modes(linearize(spec, q, **kw))
            _ = (r.omega, r.shapes, r.eigenvalues, r.damped_frequencies_hz, r.damping_ratios)

    def lin_only(kw):
        for q in poses:
            linearize(spec, q, **kw)

    def modes_only(models):
        for lin in models:
            modes(lin)

    funcs = {
        (key, v): (lambda f=f, a=a: f(a))
        for v in kwargs
        for key, f, a in [
            ("both", both, kwargs[v]),
            ("read", read, kwargs[v]),
            ("linearize", lin_only, kwargs[v]),
            ("modes", modes_only, lins[v]),
        ]
    }
    for func in funcs.values():  # warm up: plans, workspaces, imports
        func()
    print("ready", flush=True)
    for line in sys.stdin:
        key, variant, number = line.split()
        func = funcs[(key, variant)]
        t = timeit.timeit(func, number=int(number), timer=time.process_time)
        print(t / int(number) / len(poses), flush=True)
    return 0


def bench_single_baseline(baseline: str, rounds: int) -> None:
    """``linearize`` + ``modes``, each alone too, of this checkout against the code in
    ``baseline`` (a directory holding a ``platvib`` package, e.g. ``git archive REV``,
    with any extension built in place): two worker processes, one per checkout, asked
    round after round in turn (interleaved), CPU time per call, best and median of rounds."""
    here = str(Path(__file__).resolve().parents[1])
    procs = {}
    for name, path in [("this", here), ("baseline", baseline)]:
        env = dict(os.environ, PYTHONPATH=path)
        procs[name] = subprocess.Popen(
            [sys.executable, __file__, "--single-worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
    for proc in procs.values():
        assert proc.stdout.readline().strip() == "ready"
    samples = {
        (name, key, v): []
        for name in procs
        for key, _, _ in _SINGLE_CASES
        for v in ("rigid", "isolated")
    }
    for _ in range(rounds):
        for key, _, _ in _SINGLE_CASES:
            for v in ("rigid", "isolated"):
                for name, proc in procs.items():
                    proc.stdin.write(f"{key} {v} 5\n")
                    proc.stdin.flush()
                    samples[(name, key, v)].append(float(proc.stdout.readline()))
    for proc in procs.values():
        proc.stdin.close()
        proc.wait()
    print(
        f"  this checkout against {baseline} (CPU time per call, best / median of {rounds} rounds)"
    )
    for key, label, _ in _SINGLE_CASES:
        for v in ("rigid", "isolated"):
            ours, theirs = samples[("this", key, v)], samples[("baseline", key, v)]
            b_o, b_t = min(ours), min(theirs)
            m_o, m_t = statistics.median(ours), statistics.median(theirs)
            print(
                f"    {label:18s} {v:8s} this {_us(b_o)} / {_us(m_o)}   baseline {_us(b_t)}"
                f" / {_us(m_t)}   this/baseline {b_o / b_t:4.2f}x best, {m_o / m_t:4.2f}x median"
            )


def bench_frf(rounds: int) -> None:
    import control

    from platvib.analysis.frf import frf
    from platvib.analysis.linear import linearize
    from platvib.model.spec import load_model

    spec = load_model("paper")
    freq = np.linspace(1.0, 100.0, 1000)
    omega = 2 * np.pi * freq
    print("2. 1000-point frequency response against python-control")
    for label, kwargs, outputs in [
        ("8-DOF isolated, ee_z", {}, ["ee_z"]),
        ("7-DOF rigid, ee_z", {"rigid": True}, ["ee_z"]),
        ("8-DOF isolated, 3 outputs", {}, ["ee_z", "theta6", "z_s"]),
    ]:
        lin = linearize(spec, **kwargs)
        sys_ = lin.to_control(outputs)
        ours = frf(lin, outputs, freq).response
        theirs = np.asarray(control.frequency_response(sys_, omega).complex).reshape(ours.shape)
        agree = np.abs(ours - theirs).max() / np.abs(theirs).max()
        times = best_of(
            {
                "platvib frf()": lambda lin=lin, o=outputs: frf(lin, o, freq),
                "control.frequency_response": lambda s=sys_: control.frequency_response(s, omega),
            },
            number=1,
            rounds=3 * rounds,
        )
        a, b = times["platvib frf()"], times["control.frequency_response"]
        ratio = b[0] / a[0]
        verdict = "MET" if ratio >= 10 else "NOT MET"
        print(f"  {label} (agree to {agree:.1e} of the peak)")
        print(f"    platvib frf()              best {_ms(a[0])}  median {_ms(a[1])}")
        print(f"    control.frequency_response best {_ms(b[0])}  median {_ms(b[1])}")
        print(
            f"    speed-up {ratio:5.1f}x best, {b[1] / a[1]:5.1f}x median"
            f" (target >= 10x: {verdict})"
        )


def _scalar_refinement(evaluator, freq, mag):
    """The obvious alternative to refine_peaks: the same candidates, each refined by
    ``scipy.optimize.minimize_scalar(method="bounded")`` in ln f (one evaluator call per
    candidate and step)."""
    from scipy.optimize import minimize_scalar

    from platvib.analysis.peaks import _candidates

    rows, cols = _candidates(mag)
    x = np.log(freq)
    best = mag.max(axis=1).copy()
    for r, c in zip(rows, cols):
        lo, hi = x[max(c - 1, 0)], x[min(c + 1, x.size - 1)]
        func = evaluator(np.array([r]))
        res = minimize_scalar(
            lambda v, func=func: -abs(func(np.array([np.exp(v)]))[0]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-6},
        )
        best[r] = max(best[r], -res.fun)
    return best


def bench_peak_search(rounds: int) -> None:
    """refine_peaks (vectorised parabolic search, all candidates per step) against a bounded
    Brent search per candidate, on the same exact response (direct solves) of many
    configurations."""
    from platvib.analysis.batch import BatchEngine
    from platvib.analysis.peaks import refine_peaks
    from platvib.model.spec import load_model

    spec = load_model("paper")
    engine = BatchEngine(spec)
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.5, 1.5, (100, len(spec.joint_names)))
    mats = engine.matrices(q)
    fi = engine.free_idx
    m, k, c = (a[:, fi][:, :, fi] for a in (mats.M_full, mats.K_full, mats.C_full))
    b_m, b_c, b_k, direct = engine._input_vectors(mats)
    erow = mats.tool_jacobian[:, 2, fi]
    freq = np.geomspace(1.0, 100.0, 200)

    def evaluator(rows):
        def at(f_hz):
            s = 2j * np.pi * np.asarray(f_hz)[:, None, None]
            dyn = k[rows] + s * c[rows] + s * s * m[rows]
            rhs = b_k[rows] + s[:, :, 0] * b_c[rows] + (s * s)[:, :, 0] * b_m[rows]
            x = np.linalg.solve(dyn, rhs[..., None])[..., 0]
            return np.einsum("ri,ri->r", erow[rows], x) + direct[rows]

        return at

    all_rows = np.arange(len(q))
    mag = np.stack([np.abs(evaluator(all_rows)(np.full(len(q), f))) for f in freq], axis=1)
    ours = refine_peaks(evaluator, freq, mag).value
    theirs = _scalar_refinement(evaluator, freq, mag)
    agree = np.abs(ours - theirs).max() / theirs.max()
    times = best_of(
        {
            "refine_peaks": lambda: refine_peaks(evaluator, freq, mag),
            "minimize_scalar each": lambda: _scalar_refinement(evaluator, freq, mag),
        },
        number=1,
        rounds=max(3, rounds // 3),
    )
    a, b = times["refine_peaks"], times["minimize_scalar each"]
    print(f"3. peak refinement of {len(q)} configurations (200-point grid, agree to {agree:.1e})")
    print(f"    refine_peaks (vectorised)  best {_ms(a[0])}  median {_ms(a[1])}")
    print(f"    minimize_scalar each       best {_ms(b[0])}  median {_ms(b[1])}")
    print(f"    ratio {b[0] / a[0]:5.1f}x best, {b[1] / a[1]:5.1f}x median")


def bench_cli(repeats: int) -> None:
    exe = shutil.which("platvib") or str(Path(sys.executable).parent / "platvib")
    cmd = [exe, "modes", "--json"]
    print(f"4. `platvib modes --json` as a whole process ({repeats} runs)")
    durations = []
    for _ in range(repeats):
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        durations.append(time.perf_counter() - start)
        if proc.returncode != 0:
            print(f"    FAILED (exit {proc.returncode}): {proc.stderr.strip()}")
            return
    best, median = min(durations), statistics.median(durations)
    verdict = "MET" if median < 1.5 else "NOT MET"
    print(f"    min {best:.3f} s  median {median:.3f} s  max {max(durations):.3f} s")
    print(f"    target < 1.5 s: {verdict}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=15, help="interleaved rounds per figure")
    parser.add_argument("--cli-repeats", type=int, default=7, help="runs of the command line")
    parser.add_argument(
        "--single", action="store_true", help="only section 1's linearize + modes figure"
    )
    parser.add_argument(
        "--baseline",
        metavar="DIR",
        help="with --single: against the platvib package in DIR (e.g. git archive REV), "
        "interleaved in two processes",
    )
    parser.add_argument("--single-worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.single_worker:
        return single_worker()
    load = os.getloadavg()
    print(f"platvib core benchmark: {os.cpu_count()} CPUs, load average {load[0]:.2f} at start")
    if args.single:
        from platvib.model.spec import load_model

        if args.baseline:
            bench_single_baseline(args.baseline, args.rounds)
        else:
            bench_single(load_model("paper"), args.rounds)
        return 0
    bench_modes(args.rounds)
    bench_frf(args.rounds)
    bench_peak_search(args.rounds)
    bench_cli(args.cli_repeats)
    print(f"load average {os.getloadavg()[0]:.2f} at end (above ~1 the figures are pessimistic)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
