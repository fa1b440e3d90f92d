"""Benchmark of the isolator search (issue 4): 100 configurations, peak objective, 200 frequencies.

Target: the search finishes in under 10 s on one core. Printed beside it, measured in the
same run, the obvious alternatives per candidate (k, c):

- re-linearise: ``linearize(spec.with_isolator(k, c), q)`` + ``frf`` at every configuration
  (what a plain loop over candidates does);
- linearise once, solve per candidate: the z_s entries of K and C replaced, then ``frf``.

The projected time of a search by each alternative is its cost per candidate times the
number of objective evaluations the search made.

Usage: python scripts/bench_isolate.py [--configs 100] [--points 200] [--seed 0] [--rocking]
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

    from platvib.spec import parse_model, resolve_model_path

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
    args = parser.parse_args()

    from platvib.frf import frf
    from platvib.isolation import (
        IsolatorProblem,
        SearchBounds,
        design_isolator,
        sample_configurations,
        search,
    )
    from platvib.linear import linearize
    from platvib.spec import load_model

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
    evaluations = problem.evaluations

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

    # alternative 1: re-linearise every configuration for each candidate
    trial = [(1.1e5, 3000.0), (2.0e5, 5000.0), (3.3e5, 2000.0)]
    ta = time.perf_counter()
    for k, c in trial:
        worst = 0.0
        with_iso = spec.with_isolator(stiffness=k, damping=c)
        for _, q in configs:
            worst = max(worst, frf(linearize(with_iso, q), "ee_z", freq).magnitude().max())
    relin_each = (time.perf_counter() - ta) / len(trial)
    # alternative 2: linearise once, full solve per candidate
    ta = time.perf_counter()
    for k, c in trial:
        worst = 0.0
        for i in range(problem.n_configurations):
            worst = max(worst, frf(problem.linear_model(i, k, c), "ee_z", freq).magnitude().max())
    solve_each = (time.perf_counter() - ta) / len(trial)
    check = abs(worst - problem.objective(k, c / (2 * np.sqrt(k * problem.sprung_mass))))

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
        f"re-linearised check {design.verification():.1e}; alternative-2 check {check:.1e}"
    )
    print("per candidate (k, c), all configurations:")
    fast_label = (
        "fast (Woodbury rank-3 update)" if args.rocking else "fast (Sherman-Morrison update)"
    )
    print(f"  {fast_label:40} {1e3 * fast_each:9.3f} ms")
    for label, each in (
        ("linearise once, solve per candidate", solve_each),
        ("re-linearise per candidate", relin_each),
    ):
        print(f"  {label:40} {1e3 * each:9.3f} ms  ratio {each / fast_each:7.1f}x")
    print(f"projected search of {evaluations} evaluations:")
    print(f"  {'this search':40} {search_time:9.2f} s")
    for label, total in (
        ("linearise once, solve per candidate", solve_search),
        ("re-linearise per candidate", relin_search),
    ):
        print(f"  {label:40} {total:9.2f} s  ratio {total / search_time:6.1f}x")


if __name__ == "__main__":
    main()
