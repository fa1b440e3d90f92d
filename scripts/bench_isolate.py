"""Benchmark of the isolator search (issue 4): 100 configurations, peak objective, 200 frequencies.

Target: the search finishes in under 10 s on one core. The objective is the true peak over
the band (the grid's largest samples refined by direct solves, ``truepeak``); the fast path's
cost per candidate is printed with and without that refinement (grid maximum only, the
objective before issue 12). Printed beside it, measured in the same run, the obvious
alternatives per candidate (k, c), each with the same true peak (``frf.refine_peak``: the grid
then a bounded Brent search):

- re-linearise: ``linearize(spec.with_isolator(k, c), q)`` + ``refine_peak`` at every
  configuration (what a plain loop over candidates does);
- linearise once, solve per candidate: the z_s entries of K and C replaced, then
  ``refine_peak``.

The projected time of a search by each alternative is its cost per candidate times the
number of objective evaluations the search made.

With ``--rocking --objective rms3d`` (issue 5): the mount search of a rocking platform
(``--mounts symmetric``: one k and one c for every mount, default; or ``scaled``) on the
tool's 3-D RMS on an ISO 8608 class C floor driven over at 1.5 m/s (travelling profile,
uncorrelated tracks), against, per candidate:

- re-linearise: ``linearize(spec.with_mounts(k/N, c/N), q)`` + ``platform.rms_response``;
- no re-linearisation: ``platform.with_symmetric_mounts(lin, k, c)`` + ``rms_response``
  (the per-wheel responses solved afresh on the quadrature grid).

Usage: python scripts/bench_isolate.py [--configs 100] [--points 200] [--seed 0] [--rocking]
       python scripts/bench_isolate.py --rocking --objective rms3d [--configs 20]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def rocking_model(name: str):
    """The model rocking on four wheels at (+-0.4, +-0.3) m with unequal mounts above them."""
    import copy

    import tomllib

    from platvib.model.spec import parse_model, resolve_model_path

    path = resolve_model_path(name)
    doc = copy.deepcopy(tomllib.loads(path.read_text()))
    corners = [(sx * 0.4, sy * 0.3) for sx in (1, -1) for sy in (1, -1)]
    doc["platform"]["motion"] = "heave-pitch-roll"
    doc["platform"]["wheels"] = [{"xyz": [x, y, -0.2]} for x, y in corners]
    iso = doc["isolator"]
    k = iso.pop("stiffness")
    iso.pop("damping_ratio", None)
    iso.pop("damping", None)
    iso["mounts"] = [
        {"xyz": [x, y, -0.15], "stiffness": k * share, "damping_ratio": 0.2}
        for (x, y), share in zip(corners, (0.2, 0.27, 0.23, 0.3))
    ]
    return parse_model(doc, source=f"{path} (rocking)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", type=int, default=100)
    parser.add_argument("--points", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", default="paper")
    parser.add_argument(
        "--rocking",
        action="store_true",
        help="the model rocking (heave-pitch-roll) on four unequal mounts: rank-3 updates",
    )
    parser.add_argument("--objective", choices=("peak", "rms3d"), default="peak")
    parser.add_argument("--mounts", choices=("scaled", "symmetric"), default="symmetric")
    args = parser.parse_args()
    if args.objective == "rms3d":
        if not args.rocking:
            parser.error("--objective rms3d needs --rocking")
        bench_rms3d(args)
        return

    from platvib.analysis.frf import refine_peak
    from platvib.analysis.linear import linearize
    from platvib.apps.isolation import (
        IsolatorProblem,
        SearchBounds,
        design_isolator,
        sample_configurations,
        search,
    )
    from platvib.model.spec import load_model

    spec = rocking_model(args.model) if args.rocking else load_model(args.model)
    configs = sample_configurations(spec, args.configs, args.seed)
    freq = np.geomspace(1.0, 100.0, args.points)
    bounds = SearchBounds()
    linearize(spec, configs[0][1])  # warm the Pinocchio model cache, imports
    import scipy.optimize  # noqa: F401  (its import is not part of the search)

    t0 = time.perf_counter()
    problem = IsolatorProblem(spec, configs, frequency_hz=freq, reference_stiffness=1e5)
    t1 = time.perf_counter()
    best, _ = search(problem, bounds)
    t2 = time.perf_counter()
    evaluations = best.evaluations

    t3 = time.perf_counter()
    design = design_isolator(spec, configs, frequency_hz=freq, bounds=bounds, tradeoff_points=25)
    t4 = time.perf_counter()
    design_no_trade = time.perf_counter()
    design_isolator(spec, configs, frequency_hz=freq, bounds=bounds, tradeoff_points=0)
    design_no_trade = time.perf_counter() - design_no_trade

    # per-candidate cost of the fast evaluation
    reps = 200
    ta = time.perf_counter()
    for i in range(reps):
        problem.objective(1e5 + i, 0.3)
    fast_each = (time.perf_counter() - ta) / reps
    ta = time.perf_counter()
    for i in range(reps):
        np.abs(problem.response(1e5 + i, 2000.0)).max()
    grid_each = (time.perf_counter() - ta) / reps

    # alternative 1: re-linearise every configuration for each candidate
    trial = [(1.1e5, 3000.0), (2.0e5, 5000.0), (3.3e5, 2000.0)]
    ta = time.perf_counter()
    for k, c in trial:
        worst = 0.0
        with_iso = spec.with_isolator(stiffness=k, damping=c)
        for _, q in configs:
            worst = max(worst, refine_peak(linearize(with_iso, q), "ee_z", freq)[0])
    relin_each = (time.perf_counter() - ta) / len(trial)
    # alternative 2: linearise once, full solve per candidate
    ta = time.perf_counter()
    for k, c in trial:
        worst = 0.0
        for i in range(problem.n_configurations):
            worst = max(worst, refine_peak(problem.linear_model(i, k, c), "ee_z", freq)[0])
    solve_each = (time.perf_counter() - ta) / len(trial)
    fast = problem.objective(k, c / (2 * np.sqrt(k * problem.sprung_mass)))
    check = abs(worst - fast) / worst

    search_time = t2 - t0
    relin_search = evaluations * relin_each
    solve_search = t1 - t0 + evaluations * solve_each
    print(
        f"isolator search: model {spec.name}{' rocking' if args.rocking else ''}, "
        f"{args.configs} random configurations "
        f"(seed {args.seed}), peak objective, {args.points} log frequencies 1-100 Hz, one core"
    )
    rows = [
        ("prepare (linearise each configuration once, reference solves)", t1 - t0),
        (f"search ({evaluations} objective evaluations)", t2 - t1),
        ("SEARCH TOTAL (prepare + search; target < 10 s)", search_time),
        ("design_isolator with before/after reports and rigid reference", design_no_trade),
        ("design_isolator with the 25-point trade-off as well", t4 - t3),
    ]
    for label, value in rows:
        print(f"  {label:66} {value:8.3f} s")
    print(
        f"  answer: k {best.stiffness:.6g} N/m, zeta {best.zeta:.4g}, worst peak {best.value:.6g} "
        f"({', '.join(design.active_constraints) or 'no'} active); "
        f"re-linearised check {design.verification():.1e}; true peak against refine_peak "
        f"{check:.1e}"
    )
    print("per candidate (k, c), all configurations:")
    fast_label = (
        "fast (Woodbury rank-3 update)" if args.rocking else "fast (Sherman-Morrison update)"
    )
    print(f"  {fast_label + ', true peak':40} {1e3 * fast_each:9.3f} ms")
    print(
        f"  {'  of which the grid maximum only':40} {1e3 * grid_each:9.3f} ms  "
        f"(refinement x{fast_each / grid_each:.1f})"
    )
    for label, each in (
        ("linearise once, solve + refine_peak", solve_each),
        ("re-linearise + refine_peak", relin_each),
    ):
        print(f"  {label:40} {1e3 * each:9.3f} ms  ratio {each / fast_each:7.1f}x")
    print(f"projected search of {evaluations} evaluations:")
    print(f"  {'this search':40} {search_time:9.2f} s")
    for label, total in (
        ("linearise once, solve + refine_peak", solve_search),
        ("re-linearise + refine_peak", relin_search),
    ):
        print(f"  {label:40} {total:9.2f} s  ratio {total / search_time:6.1f}x")


def bench_rms3d(args) -> None:
    """The rocking mount search on the tool's 3-D RMS (travelling profile)."""
    import math

    from platvib.analysis.excitation import iso8608
    from platvib.analysis.linear import linearize
    from platvib.analysis.responses import rms_response
    from platvib.apps.isolation import (
        TOOL_AXES,
        IsolatorProblem,
        SearchBounds,
        design_isolator,
        sample_configurations,
        search,
        with_symmetric_mounts,
    )

    speed, gamma = 1.5, 0.0
    spec = rocking_model(args.model)
    n_m = len(spec.isolator.mounts)
    configs = sample_configurations(spec, args.configs, args.seed)
    psd = iso8608("C", speed)
    bounds = SearchBounds()
    kw = dict(objective="rms3d", psd=psd, mounts=args.mounts, track_coherence=gamma)
    linearize(spec, configs[0][1])  # warm the Pinocchio model cache, imports
    import scipy.optimize  # noqa: F401  (its import is not part of the search)

    t0 = time.perf_counter()
    problem = IsolatorProblem(spec, configs, reference_stiffness=1e5, **kw)
    t1 = time.perf_counter()
    best, _ = search(problem, bounds)
    t2 = time.perf_counter()
    evaluations = best.evaluations
    t3 = time.perf_counter()
    design = design_isolator(spec, configs, bounds=bounds, tradeoff_points=0, **kw)
    t4 = time.perf_counter()

    reps = 50
    ta = time.perf_counter()
    for i in range(reps):
        problem.objective(1e5 + i, 0.3)
    fast_each = (time.perf_counter() - ta) / reps

    freq = problem.rms_frequency_hz
    trial = [(1.4e5, 4000.0), (2.0e5, 5000.0)]

    def worst3d(lin_of) -> float:
        worst = 0.0
        for i in range(len(configs)):
            rms = rms_response(lin_of(i), TOOL_AXES, freq, psd, speed=speed, coherence=gamma)
            worst = max(worst, math.sqrt(float(np.sum(rms**2))))
        return worst

    symmetric = args.mounts == "symmetric"
    base = [linearize(spec, q) for _, q in configs]
    ta = time.perf_counter()
    for k, c in trial:
        if symmetric:
            with_m = spec.with_mounts(stiffness=k / n_m, damping=c / n_m)
        else:
            with_m = spec.with_isolator(stiffness=k, damping=c)
        worst3d(lambda i, m=with_m: linearize(m, configs[i][1]))
    relin_each = (time.perf_counter() - ta) / len(trial)
    ta = time.perf_counter()
    for k, c in trial:
        if symmetric:
            slow = worst3d(lambda i, k=k, c=c: with_symmetric_mounts(base[i], k / n_m, c / n_m))
        else:
            slow = worst3d(lambda i, k=k, c=c: problem.linear_model(i, k, c))
    solve_each = (time.perf_counter() - ta) / len(trial)
    k, c = trial[-1]
    fast = problem.objective(k, c / (2 * math.sqrt(k * problem.sprung_mass)))
    check = abs(fast - slow) / slow  # Simpson (package) against trapezoid on the same nodes

    search_time = t2 - t0
    print(
        f"mount search: model {spec.name} rocking, {n_m} mounts ({args.mounts}), "
        f"{args.configs} random configurations (seed {args.seed}), objective rms3d "
        f"(ISO 8608 C at {speed:g} m/s, travelling, coherence {gamma:g}, "
        f"{freq.size} log nodes 1-100 Hz), one core"
    )
    rows = [
        ("prepare (linearise each configuration once, reference solves)", t1 - t0),
        (f"search ({evaluations} objective evaluations)", t2 - t1),
        ("SEARCH TOTAL (prepare + search)", search_time),
        ("design_isolator with before/after reports and rigid reference", t4 - t3),
    ]
    for label, value in rows:
        print(f"  {label:66} {value:8.3f} s")
    a = design.after
    print(
        f"  answer: total k {best.stiffness:.6g} N/m "
        f"({'each' if symmetric else 'mean'} {best.stiffness / n_m:.6g}), "
        f"zeta {best.zeta:.4g}, worst 3-D RMS {best.value:.6g} m "
        f"(x {a.rms_ee_x_m:.4g}, y {a.rms_ee_y_m:.4g}, z {a.rms_ee_z_m:.4g} m at "
        f"{a.rms_3d_configuration}); sag {design.static_sag_m:.4g} m; "
        f"{', '.join(design.active_constraints) or 'no'} active"
    )
    print(
        f"  before (model's mounts) 3-D RMS {design.before.rms_3d_m:.6g} m, rigid wheels "
        f"{design.rigid.rms_3d_m:.6g} m; re-linearised check {design.verification():.1e}; "
        f"half-grid change {problem.tool3d_convergence(best.stiffness, design.damping):.1e}; "
        f"trapezoid vs Simpson on the same nodes {check:.1e}"
    )
    print("per candidate (k, c), all configurations:")
    alt = "with_symmetric_mounts" if symmetric else "mount block replaced"
    fast_label = "fast (rank-3 update, modal)" if problem._t_modal is not None else "fast (rank-3)"
    print(f"  {fast_label + ', two track columns':44} {1e3 * fast_each:9.3f} ms")
    for label, each in (
        (f"{alt} + rms_response", solve_each),
        ("re-linearise + rms_response", relin_each),
    ):
        print(f"  {label:44} {1e3 * each:9.3f} ms  ratio {each / fast_each:7.1f}x")
    print(f"projected search of {evaluations} evaluations:")
    print(f"  {'this search':44} {search_time:9.2f} s")
    for label, total in (
        (f"{alt} + rms_response", t1 - t0 + evaluations * solve_each),
        ("re-linearise + rms_response", evaluations * relin_each),
    ):
        print(f"  {label:44} {total:9.2f} s  ratio {total / search_time:6.1f}x")


if __name__ == "__main__":
    main()
