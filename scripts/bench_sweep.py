"""Benchmark of the sweep engine against a plain per-configuration loop, measured in one run.

Model: the rigid paper model (z_s + 6 joints, 7 DOF; gravity on). Figures printed:

1. natural frequencies only, one worker: vectorised engine vs. a plain loop
   (``pinocchio.crba`` + gravity stiffness + ``scipy.linalg.eigh(K, M)`` per configuration)
   -> configurations/s and the ratio;
2. the engine with ``peak_ee_z`` (fields f,peak: the true maximum over the band, Newton ascent
   on the modal superposition) beside the grid version it replaced (the largest of 100 grid
   samples of the same modal sum, several per cent low), and with every field;
3. whole sweeps (Parquet parts written) with 1 and 2 local worker processes -> the ratio;
4. ``--memory``: 10 million configurations streamed through a sweep (fields f) with the peak
   resident set size (long: about two minutes);
5. a URDF arm (panda, isolated, gravity on; configurations drawn in the joint ranges): the
   engine's stacked path (``linearize_stack``: Pinocchio per configuration into stacked
   arrays, then the stacked modal pipeline) against the per-configuration loop it replaced
   (``linearize`` + ``modes`` (+ ``true_peak``, ``static_sag``) per row, copied below as
   :func:`loop_evaluate`), fields ``f`` and every field, CPU time and wall clock, interleaved
   in one run; and against 5,471 configurations/s (fields f), the compiled kernel's figure
   on this machine before it was removed (the loop then ran 3,920/s).

Usage::

    python scripts/bench_sweep.py            # 1-3 and 5
    python scripts/bench_sweep.py --urdf     # 5 only
    python scripts/bench_sweep.py --memory   # 4 (add --memory-points N to change the size)
    python scripts/bench_sweep.py --quick    # smaller sizes, for a smoke test
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import sys
import tempfile
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one worker = one core

import numpy as np  # noqa: E402


def _best(run, n: int, repeats: int) -> tuple[float, float]:
    """Best wall-clock and CPU-time rates [1/s] of ``run()`` doing n items, over repeats."""
    wall = cpu = 0.0
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        run()
        wall = max(wall, n / (time.perf_counter() - t0))
        cpu = max(cpu, n / max(time.process_time() - c0, 1e-9))
    return wall, cpu


def rate_engine(engine, n: int, fields, chunk: int = 20_000, repeats: int = 3):
    """Best configurations/s (wall, CPU) of the engine over runs of n random configurations."""
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (n, len(engine.joint_names)))
    engine.evaluate(q[:100], fields)  # warm-up

    def run():
        for start in range(0, n, chunk):
            engine.evaluate(q[start : start + chunk], fields)

    return _best(run, n, repeats)


class GridPeakEngine:
    """The grid version of ``peak_ee_z`` (before the true peak): the largest of the 100 samples
    of the modal superposition on the 1-100 Hz grid, pairs in real arithmetic, for timing.

    Rows without n complex pairs, or with close eigenvalues, keep the engine's own path.
    """

    @staticmethod
    def make(spec):
        from platvib.analysis import batch, batch_peaks

        class Engine(batch.BatchEngine):
            def _peak(self, mats, m, k, c, ct, linv, lam, vec, unstable):
                n = self.free_idx.size
                tol = 1e-9 * np.abs(lam)
                close = batch._close_eigenvalues(lam)
                paired = (np.count_nonzero(lam.imag > tol, axis=1) == n) & ~close & ~unstable
                # the few other rows (a real root, close eigenvalues) by the engine's own path
                peak, hz, edge = super()._peak(mats, m, k, c, ct, linv, lam, vec, unstable | paired)
                fi = self._free_slice
                b_m, b_c, b_k, direct = self._input_vectors(mats)
                inputs = batch_peaks.PeakInputs(
                    m=m, k=k, c=c, ct=ct, linv=linv, lam=lam, vec=vec, poles=lam[:, :n],
                    b_m=b_m, b_c=b_c, b_k=b_k, erow=mats.tool_jacobian[:, 2, fi], direct=direct,
                )  # fmt: skip
                h_inf, res = batch_peaks._modal_residues(inputs, close)
                rows = np.flatnonzero(paired)
                for s in range(0, rows.size, 2048):
                    sub = rows[s : s + 2048]
                    grid_peak, grid_w = _grid_pairs(
                        h_inf[sub], lam[sub], res[sub], n, 2 * np.pi * self.frequency_hz
                    )
                    peak[sub], hz[sub] = grid_peak, grid_w / (2 * np.pi)
                return peak, hz, edge

        return Engine(spec)


def _grid_pairs(h_inf, lam, res, n, omega):
    """Largest |H| on the grid per row, pair by pair in real arithmetic (the replaced loop)."""
    order = np.argsort(-lam.imag, axis=1)[:, :n]
    lu = np.ascontiguousarray(np.take_along_axis(lam, order, axis=1).T)
    cu = np.ascontiguousarray(np.take_along_axis(res, order, axis=1).T)
    a0 = -2.0 * (cu * lu.conj()).real
    b1 = 2.0 * cu.real
    p0 = lu.real**2 + lu.imag**2
    p1 = -2.0 * lu.real
    best = np.full(lam.shape[0], -1.0)
    arg = np.zeros(lam.shape[0], dtype=np.intp)
    for i, w in enumerate(omega):
        rc = p0 - w * w
        den = 1.0 / (rc * rc + p1 * p1 * w * w)
        re = ((a0 * rc + b1 * p1 * w * w) * den).sum(axis=0) + h_inf
        im = ((b1 * rc - a0 * p1) * w * den).sum(axis=0)
        m2 = re * re + im * im
        better = m2 > best
        best[better] = m2[better]
        arg[better] = i
    return np.sqrt(best), omega[arg]


def rate_plain_loop(spec, n: int, repeats: int = 3):
    """Best configurations/s (wall, CPU) of the obvious loop: CRBA + gravity stiffness + eigh."""
    import scipy.linalg

    from platvib.model.multibody import build

    rb = build(spec)
    names = rb.dof_names
    free = [i for i, name in enumerate(names) if name != spec.input_dof()]
    k_spring = np.zeros(len(names))
    for i, joint in enumerate(spec.joints):
        k_spring[len(names) - len(spec.joints) + i] = joint.stiffness
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (n, len(spec.joints)))
    ix = np.ix_(free, free)

    def run():
        for qi in q:
            qv = rb.q_full(qi)
            m = rb.mass_matrix(qv)
            k = np.diag(k_spring) + rb.gravity_derivative(qv)
            w2 = scipy.linalg.eigh(k[ix], m[ix], eigvals_only=True)
            np.sqrt(w2) / (2 * np.pi)

    return _best(run, n, repeats)


def check_agreement(spec, engine, n: int = 50) -> float:
    """Largest relative difference of f*_hz between the engine and platvib.analysis.modes."""
    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes

    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, (n, len(spec.joints)))
    out = engine.evaluate(q, ("f",))
    worst = 0.0
    for row, qi in enumerate(q):
        ref = modes(linearize(spec, list(qi))).natural_frequencies_hz
        got = np.array([out[f"f{r + 1}_hz"][row] for r in range(ref.size)])
        worst = max(worst, float(np.max(np.abs(got - ref) / ref)))
    return worst


def check_grid_error(spec, engine, grid_engine, n: int = 2000) -> tuple[float, float]:
    """Median and worst shortfall [%] of the grid version's peak_ee_z against the true peak."""
    q = np.random.default_rng(4).uniform(-np.pi, np.pi, (n, len(spec.joints)))
    true = engine.evaluate(q, ("peak",))["peak_ee_z"]
    grid = grid_engine.evaluate(q, ("peak",))["peak_ee_z"]
    low = (1.0 - grid / true) * 100.0
    return float(np.nanmedian(low)), float(np.nanmax(low))


def rate_sweep(spec, samples: int, workers: int, fields: str, chunk: int) -> tuple[float, float]:
    """Configurations/s of a whole sweep (Parquet written), and its wall time [s]."""
    from platvib.apps.sweep import make_plan, run_sweep

    plan = make_plan(spec, model="paper", samples=samples, seed=2, fields=fields, chunk_size=chunk)
    out = tempfile.mkdtemp(prefix="platvib-bench-")
    try:
        t0 = time.perf_counter()
        run_sweep(plan, os.path.join(out, "s"), workers=workers, progress=False)
        wall = time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return samples / wall, wall


def loop_evaluate(engine, q: np.ndarray, fields) -> dict:
    """The per-configuration path a URDF arm's sweep took before the stacked one, as the
    baseline: :func:`platvib.analysis.batch_fallback.fallback_evaluate` (one ``linearize``
    and ``modes`` per row, ``true_peak`` for the peak and ``static_sag`` for the sag), which
    rocking platforms still take."""
    from platvib.analysis.batch_fallback import fallback_evaluate

    return fallback_evaluate(engine, q, fields)


def urdf_figure(scale: float, rounds: int = 3) -> None:
    """Figure 5: the stacked path of a URDF arm against the per-configuration loop."""
    import warnings

    from platvib.analysis.batch import FIELDS, BatchEngine
    from platvib.model.spec import load_model

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the URDF's data warnings
        spec = load_model("panda")
    engine = BatchEngine(spec)
    lo, hi = np.array([spec.joint_range(n) for n in spec.joint_names]).T
    q = np.random.default_rng(6).uniform(lo, hi, (int(20_000 * scale), lo.size))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        got = engine.evaluate(q[:200])
        want = loop_evaluate(engine, q[:200], FIELDS)
    worst = 0.0
    for name, ref in want.items():
        ok = ~np.isnan(ref)
        assert np.array_equal(ok, ~np.isnan(got[name])), name
        absolute = name.startswith(("zeta", "mass_frac", "peak_ee_z_at"))
        scale_ref = 1.0 if absolute or name in spec.joint_names else np.abs(ref[ok])
        if ok.any():
            worst = max(worst, float(np.max(np.abs(got[name][ok] - ref[ok]) / scale_ref)))
    print(
        f"URDF arm panda (isolated, DOFs {len(spec.dof_names())}): stacked path vs the "
        f"per-configuration loop on 200 configurations, every field: max difference {worst:.1e} "
        "(relative; absolute on zeta, mass fractions and the edge flag)"
    )
    for fields, n_stack, n_loop in (
        (("f",), int(20_000 * scale), int(2_000 * scale)),
        (FIELDS, int(4_000 * scale), max(int(200 * scale), 20)),
    ):
        best = {"stack": (0.0, 0.0), "loop": (0.0, 0.0)}
        for _ in range(rounds):  # interleaved, the best round of each
            for key, run, n in (
                ("stack", lambda n=n_stack, f=fields: engine.evaluate(q[:n], f), n_stack),
                ("loop", lambda n=n_loop, f=fields: loop_evaluate(engine, q[:n], f), n_loop),
            ):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    wall, cpu = _best(run, n, 1)
                best[key] = (max(best[key][0], wall), max(best[key][1], cpu))
        (s_wall, s_cpu), (l_wall, l_cpu) = best["stack"], best["loop"]
        target = (
            f"; against the removed kernel's 5,471/s: {s_cpu / 5471:.1f}x per CPU-s "
            f"({'PASS' if s_cpu >= 5471 else 'FAIL'})"
            if fields == ("f",)
            else ""
        )
        print(
            f"  fields {','.join(fields)}: stacked {s_cpu:,.0f} cfg/CPU-s ({s_wall:,.0f} wall), "
            f"per-configuration loop {l_cpu:,.0f} cfg/CPU-s ({l_wall:,.0f} wall); ratio "
            f"{s_cpu / l_cpu:.1f}x per CPU-s ({s_wall / l_wall:.1f}x wall){target}"
        )


def memory_run(spec, points: int, chunk: int) -> None:
    from platvib.apps.sweep import make_plan, run_sweep

    plan = make_plan(spec, model="paper", samples=points, seed=3, fields="f", chunk_size=chunk)
    out = tempfile.mkdtemp(prefix="platvib-bench-mem-")
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    try:
        t0 = time.perf_counter()
        result = run_sweep(plan, os.path.join(out, "s"), progress=sys.stderr.isatty())
        wall = time.perf_counter() - t0
        size = sum(
            os.path.getsize(os.path.join(out, "s", f)) for f in os.listdir(os.path.join(out, "s"))
        )
    finally:
        shutil.rmtree(out, ignore_errors=True)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"memory: {result.points:,} configurations (fields f, chunks of {chunk:,}) in {wall:.1f} s "
        f"= {result.points / wall:,.0f} cfg/s incl. Parquet ({size / 1e9:.2f} GB written); "
        f"peak RSS {peak:.0f} MB (before the sweep {rss0:.0f} MB); target < 1024 MB: "
        f"{'PASS' if peak < 1024 else 'FAIL'}"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    parser.add_argument("--memory", action="store_true", help="the 10-million streaming run only")
    parser.add_argument("--memory-points", type=int, default=10_000_000)
    parser.add_argument("--urdf", action="store_true", help="the URDF arm's figure (5) only")
    args = parser.parse_args(argv)

    from platvib.analysis.batch import BatchEngine
    from platvib.model.spec import load_model

    spec = load_model("paper").rigid()
    if args.memory:
        memory_run(spec, args.memory_points, 50_000)
        return 0
    scale = 0.1 if args.quick else 1.0
    if args.urdf:
        urdf_figure(scale)
        return 0
    engine = BatchEngine(spec)
    print(f"model paper (rigid, gravity {spec.gravity} m/s^2): DOFs {', '.join(spec.dof_names())}")
    print(
        f"engine vs platvib.analysis.modes on 50 random configurations: max rel. diff of f = "
        f"{check_agreement(spec, engine):.1e}"
    )
    print(
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; rates are wall-clock "
        "(and per CPU-second of this process, which the machine's load does not change)"
    )
    n_fast = int(200_000 * scale)
    # interleaved (engine, loop, engine, loop, ...) so that both see the same machine load;
    # the best of the rounds of each
    fast = fast_cpu = slow = slow_cpu = 0.0
    for _ in range(4):
        f_wall, f_cpu = rate_engine(engine, n_fast, ("f",), repeats=1)
        s_wall, s_cpu = rate_plain_loop(spec, int(2_000 * scale), repeats=1)
        fast, fast_cpu = max(fast, f_wall), max(fast_cpu, f_cpu)
        slow, slow_cpu = max(slow, s_wall), max(slow_cpu, s_cpu)
    print(
        f"natural frequencies, 1 worker: engine {fast:,.0f} cfg/s ({fast_cpu:,.0f} per CPU-s); "
        f"plain loop (crba + gravity stiffness + scipy eigh) {slow:,.0f} cfg/s ({slow_cpu:,.0f} "
        f"per CPU-s); ratio {fast / slow:.1f}x ({fast_cpu / slow_cpu:.1f}x per CPU-s) "
        f"(targets >= 100,000 cfg/s: {'PASS' if fast >= 1e5 else 'FAIL'}, "
        f">= 10x: {'PASS' if fast / slow >= 10 else 'FAIL'})"
    )
    grid_engine = GridPeakEngine.make(spec)
    n_peak = int(100_000 * scale)
    peak = peak_cpu = grid = grid_cpu = 0.0
    for _ in range(3):  # interleaved, best of the rounds of each
        p_wall, p_cpu = rate_engine(engine, n_peak, ("f", "peak"), repeats=1)
        g_wall, g_cpu = rate_engine(grid_engine, n_peak, ("f", "peak"), repeats=1)
        peak, peak_cpu = max(peak, p_wall), max(peak_cpu, p_cpu)
        grid, grid_cpu = max(grid, g_wall), max(grid_cpu, g_cpu)
    low, worst = check_grid_error(spec, engine, grid_engine)
    every, every_cpu = rate_engine(engine, int(100_000 * scale), None)
    print(
        f"with peak_ee_z (fields f,peak), 1 worker: true peak {peak:,.0f} cfg/s ({peak_cpu:,.0f} "
        f"per CPU-s; target >= 20,000: {'PASS' if peak >= 2e4 else 'FAIL'}); grid version "
        f"{grid:,.0f} cfg/s ({grid_cpu:,.0f} per CPU-s); ratio {peak / grid:.2f}x "
        f"({peak_cpu / grid_cpu:.2f}x per CPU-s); the grid version reads {low:.1f} % low in the "
        f"median, {worst:.1f} % worst; every field (f,zeta,mass,peak,sag): {every:,.0f} cfg/s "
        f"({every_cpu:,.0f} per CPU-s)"
    )
    samples = int(240_000 * scale)
    one, t1 = rate_sweep(spec, samples, 1, "f,peak", 20_000)
    two, t2 = rate_sweep(spec, samples, 2, "f,peak", 20_000)
    print(
        f"whole sweep, {samples:,} configurations, fields f,peak, Parquet written: 1 worker "
        f"{one:,.0f} cfg/s ({t1:.1f} s), 2 workers {two:,.0f} cfg/s ({t2:.1f} s); ratio "
        f"{two / one:.2f}x (target >= 1.7x: {'PASS' if two / one >= 1.7 else 'FAIL'}; "
        f"{os.cpu_count()} cores, shared)"
    )
    urdf_figure(scale)
    return 0


if __name__ == "__main__":
    sys.exit(main())
