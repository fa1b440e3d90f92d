"""Speed of model updating (issue 17 asks: a fit of 6 stiffnesses to 32 measured modes < 2 s;
a design of 8 poses from 2,000 candidates < 10 s).

Measured in the same run, on the rigid seed-paper model (6 joint stiffnesses), 8 poses x 4
modes simulated from a truth 20 % off with 0.1 % noise:

- ``fit()``: :func:`platvib.apps.identify.fit` (every pose linearised once, analytic
  sensitivities, one small eigenproblem per pose and update), the whole API call;
- ``naive fit``: the obvious alternative: scipy ``least_squares`` with a finite-difference
  Jacobian, every residual evaluation linearising every pose again
  (:func:`~platvib.analysis.linear.linearize` + :func:`~platvib.analysis.modes.modes`);
- ``design()``: :func:`platvib.apps.identify.design`, 8 of 2,000 candidates, 4 modes,
  greedy + exchange, 200 random comparison sets;
- ``naive design``: its Fisher blocks alone computed the obvious way, one
  ``linearize`` + ``modes`` per candidate and central differences per parameter.

Usage: ``python scripts/bench_identify.py [--repeat 3]``. Prints best-of-``repeat`` wall-clock
and process CPU times and the ratios.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes
from platvib.apps.identify import design, fit, select_parameters, simulate_modes, updated_spec
from platvib.model.spec import load_model


def _best(fn, repeat):
    wall, cpu, out = np.inf, np.inf, None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu, out


def _naive_fit(spec, params, data):
    from scipy.optimize import least_squares

    sigma = data.frequency_std()

    def residuals(x):
        s = updated_spec(spec, params, {p.name: v for p, v in zip(params, np.exp(x))})
        f = np.array([modes(linearize(s, list(q))).natural_frequencies_hz for q in data.poses])
        return (f[data.pose, data.mode - 1] - data.frequency_hz) / sigma

    x0 = np.log([p.value for p in params])
    return np.exp(least_squares(residuals, x0, method="trf", xtol=1e-12).x)


def _naive_fisher(spec, params, poses, n_modes, h=1e-6):
    blocks = []
    for q in poses:
        rows = []
        for p in params:
            f = []
            for sign in (1, -1):
                s = updated_spec(spec, params, {p.name: p.value * np.exp(sign * h)})
                f.append(modes(linearize(s, list(q))).natural_frequencies_hz[:n_modes])
            rows.append((f[0] - f[1]) / (2 * h))
        s_w = np.array(rows).T / (1e-3 * f[0][:, None])
        blocks.append(s_w.T @ s_w)
    return np.array(blocks)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    spec = load_model("paper").rigid()
    params = select_parameters(spec)
    rng = np.random.default_rng(1)
    truth = updated_spec(spec, params, {p.name: p.value * 1.2 for p in params})
    poses = rng.uniform(-2.5, 2.5, size=(8, 6))
    data = simulate_modes(truth, poses, 4, seed=2)
    print(f"fit: {len(params)} stiffnesses, {data.n} measured modes at {len(poses)} poses")
    w1, c1, res = _best(lambda: fit(spec, data, params), args.repeat)
    w2, c2, naive = _best(lambda: _naive_fit(spec, params, data), 1)
    agree = np.abs(naive / res.values - 1)[res.identifiable].max()
    print(f"  fit()        {w1:8.3f} s wall {c1:8.3f} s cpu   (limit 2 s)")
    print(f"  naive fit    {w2:8.3f} s wall {c2:8.3f} s cpu   ratio {w2 / w1:6.1f}x wall")
    print(f"  identifiable estimates agree to {agree:.1e} (relative)")

    print("design: 8 poses from 2,000 candidates, 4 modes")
    w3, c3, plan = _best(lambda: design(spec, 8, candidates=2000, n_modes=4), args.repeat)
    sub = plan.candidates[:100]
    w4, c4, _ = _best(lambda: _naive_fisher(spec, params, sub, 4), 1)
    w4, c4 = w4 * len(plan.candidates) / len(sub), c4 * len(plan.candidates) / len(sub)
    print(f"  design()     {w3:8.3f} s wall {c3:8.3f} s cpu   (limit 10 s)")
    print(
        f"  naive Fisher {w4:8.3f} s wall {c4:8.3f} s cpu   ratio {w4 / w3:6.1f}x wall "
        "(blocks only; timed on 100 candidates, scaled to 2,000)"
    )
    print(
        f"  D-criterion {plan.d_criterion:.3f} vs random median {plan.random_median_d:.3f} "
        f"(+{plan.d_criterion - plan.random_median_d:.2f}: det ratio "
        f"{np.exp(plan.d_criterion - plan.random_median_d):.3g})"
    )


if __name__ == "__main__":
    main()
