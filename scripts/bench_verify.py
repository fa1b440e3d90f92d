"""Benchmark of ``platvib verify``: the sinestream check against a plain solve_ivp sinestream.

Measured in the same run, on one core (BLAS threads pinned to 1):

1. ``platvib verify`` as a whole process (100 frequencies, 1-100 Hz, 7-DOF rigid model,
   nonlinear Pinocchio dynamics, plot written): the issue's target is under 60 s.
2. On the same frequencies (a subset of the grid by default, all with ``--full``):
   - platvib's nonlinear sinestream (exponential integrator, Pinocchio),
   - platvib's linear sinestream (exact discretisation by the matrix exponential),
   - the obvious alternative: ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-6, atol 1e-12)
     of the same linear model with the same ramp, settling and DFT, and its stiff solver
     Radau with the Jacobian given,
   with their times, the ratios, and each one's largest deviation from the analytic response.

Usage: ``python scripts/bench_verify.py [--model paper] [--isolated] [--every 10 | --full]``
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402


def _max_rel(estimate: np.ndarray, analytic: np.ndarray) -> float:
    mag = np.abs(analytic)
    mask = mag > 0.01 * mag.max(axis=1, keepdims=True)
    return float((np.abs(np.abs(estimate) - mag)[mask] / mag[mask]).max())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="paper")
    parser.add_argument("--isolated", action="store_true", help="the 8-DOF isolated variant")
    parser.add_argument("--every", type=int, default=10, help="solve_ivp on every N-th frequency")
    parser.add_argument("--full", action="store_true", help="solve_ivp on all 100 frequencies")
    args = parser.parse_args()

    from platvib.analysis.frf import frequency_grid, frf
    from platvib.analysis.linear import linearize
    from platvib.apps.simulate import Simulator, sinestream, solve_ivp_sinestream
    from platvib.model.spec import load_model

    spec = load_model(args.model)
    if not args.isolated:
        spec = spec.rigid()
    lin = linearize(spec)
    outputs = (spec.joint_names[-1], "ee_z")
    print(f"model {spec.name} ({lin.variant}, {len(lin.dof_names)} DOF), outputs {outputs}")

    # 1. the command as a whole process
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "platvib", "verify", args.model, "--json"]
        cmd += ["--plot", str(Path(tmp) / "verify.png")]
        if not args.isolated:
            cmd.append("--rigid")
        started = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - started
    doc = json.loads(done.stdout)
    print(
        f"platvib verify: {doc['frequencies']} frequencies in {wall:.1f} s wall "
        f"({doc['seconds']:.1f} s sinestream), max_rel_error {doc['max_rel_error']:.2e}, "
        f"max_phase_error_deg {doc['max_phase_error_deg']:.2e}  [target < 60 s]"
    )

    # 2. the same frequencies three ways
    grid = frequency_grid(1.0, 100.0, 100)
    freq = grid if args.full else grid[:: args.every]
    analytic = frf(lin, outputs, freq).response
    sim = Simulator(lin)
    t0 = time.perf_counter()
    nonlinear = sinestream(lin, freq, outputs=outputs, simulator=sim)
    t_nl = time.perf_counter() - t0
    t0 = time.perf_counter()
    linear = sinestream(lin, freq, outputs=outputs, linear=True, simulator=sim)
    t_lin = time.perf_counter() - t0
    t0 = time.perf_counter()
    ivp = solve_ivp_sinestream(lin, freq, outputs=outputs, method="RK45", rtol=1e-6, atol=1e-12)
    t_ivp = time.perf_counter() - t0
    t0 = time.perf_counter()
    radau = solve_ivp_sinestream(lin, freq, outputs=outputs, method="Radau", rtol=1e-6, atol=1e-12)
    t_radau = time.perf_counter() - t0
    print(f"\nsame {freq.size} frequencies ({freq[0]:g}-{freq[-1]:g} Hz), same ramp/settling/DFT:")
    print(f"{'method':48s} {'time [s]':>9} {'vs RK45':>8} {'max rel err':>12}")
    rows = [
        ("scipy solve_ivp RK45 (linear model)", t_ivp, ivp),
        ("scipy solve_ivp Radau, Jacobian given (linear)", t_radau, radau),
        ("platvib sinestream, nonlinear (Pinocchio, ETD)", t_nl, nonlinear.response),
        ("platvib sinestream, linear (matrix exponential)", t_lin, linear.response),
    ]
    for name, seconds, resp in rows:
        print(f"{name:48s} {seconds:9.2f} {t_ivp / seconds:7.1f}x {_max_rel(resp, analytic):12.2e}")
    print(
        f"\nspeed-up over solve_ivp RK45: nonlinear {t_ivp / t_nl:.1f}x, linear "
        f"{t_ivp / t_lin:.1f}x [target >= 10x]; over Radau: nonlinear {t_radau / t_nl:.1f}x, "
        f"linear {t_radau / t_lin:.1f}x"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
