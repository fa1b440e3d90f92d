"""Speed of the stiffness observer: samples per second per filter (issue 6 asks >= 10,000).

Measured in the same run, on the same 10 s chirp record at 1 kHz (k/m = 1e4 s^-2):

- ``filterpy loop``: the plainest filterpy loop, ``ExtendedKalmanFilter.predict`` +
  ``update`` per sample, with ``predict_x`` overridden by the observer's exact
  discretisation (:func:`platvib.apps.estimation.ImpedanceEKF`); the baseline.
- ``lean loop``: the same EKF equations without filterpy's per-step bookkeeping
  (:class:`platvib.apps.estimation.LeanEKF`; equal to the filterpy one to 1e-9, see the tests).
- ``estimate()``: the whole batch API (warm-up fit, noise matching, EKF over all samples,
  checks), lean backend.
- ``StiffnessObserver.step``: the streaming API, one call per sample, an Estimate with
  standard deviations returned every step (default band-limited hold, and ``zoh``).
- ``frequency_fit`` / ``estimate_record``: the offline fit of the whole record, and the
  default of ``platvib estimate`` (the fit, the EKF beside it, compared), as samples per
  second of record.

Usage: ``python scripts/bench_estimation.py [--repeat 3] [--samples 10001]``.
Prints best-of-``repeat`` rates by wall clock and by process CPU time (the latter is what
one filter costs on a core of its own, when other jobs share the machine) and the ratios
to the filterpy loop.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from platvib.apps.estimation import (
    ImpedanceEKF,
    LeanEKF,
    StiffnessObserver,
    estimate,
    estimate_record,
    frequency_fit,
    simulate,
)


def _loop(cls, data, n):
    x0 = np.array([0.0, 0.0, -1.0, -0.1, 1.0])
    P0 = np.diag([1e-6, 1.0, 0.09, 0.01, 0.09])
    ekf = cls(x0, P0, 1e-6, q_drift=1e-6)
    # dimensionless units, as the observer feeds them
    omega = 100.0
    ys = float(np.sqrt(np.mean(data.position**2)))
    tau = data.time * omega
    ft = data.force / (1e4 * ys)
    yt = data.position / ys
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(1, n):
        ekf.step(ft[i - 1], ft[i], tau[i] - tau[i - 1], 1e-3, yt[i])
    return time.perf_counter() - t0, time.process_time() - c0


def _batch(data, n):
    t0, c0 = time.perf_counter(), time.process_time()
    estimate(data.time[:n], data.force[:n], data.position[:n])
    return time.perf_counter() - t0, time.process_time() - c0


def _stream(data, n, hold="band-limited"):
    obs = StiffnessObserver(hold=hold)
    f, y, t = data.force, data.position, data.time
    t0, c0 = time.perf_counter(), time.process_time()
    obs.step(f[0], y[0])
    for i in range(1, n):
        obs.step(f[i], y[i], t[i] - t[i - 1])
    return time.perf_counter() - t0, time.process_time() - c0


def _whole(fn, data, n):
    t0, c0 = time.perf_counter(), time.process_time()
    fn(data.time[:n], data.force[:n], data.position[:n])
    return time.perf_counter() - t0, time.process_time() - c0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--samples", type=int, default=10001)
    args = parser.parse_args(argv)
    n = args.samples
    data = simulate(1e4, 1.0, duration=(n - 1) / 1000.0, rate_hz=1000.0, seed=0)
    cases = {
        "filterpy loop (baseline)": lambda: _loop(ImpedanceEKF, data, n),
        "lean loop": lambda: _loop(LeanEKF, data, n),
        "estimate() batch API": lambda: _batch(data, n),
        "StiffnessObserver.step": lambda: _stream(data, n),
        "StiffnessObserver.step zoh": lambda: _stream(data, n, "zoh"),
        "frequency_fit (record)": lambda: _whole(frequency_fit, data, n),
        "estimate_record (auto)": lambda: _whole(estimate_record, data, n),
    }
    wall, cpu = {}, {}
    for name, fn in cases.items():
        fn()  # warm up imports and caches
        runs = [fn() for _ in range(args.repeat)]
        wall[name] = (n - 1) / min(r[0] for r in runs)
        cpu[name] = (n - 1) / min(r[1] for r in runs)
    base_w, base_c = wall["filterpy loop (baseline)"], cpu["filterpy loop (baseline)"]
    print(f"{n} samples ({(n - 1) / 1000:g} s at 1 kHz), best of {args.repeat}")
    print(
        f"{'':28} {'samples/s':>10} {'vs filterpy':>12} {'CPU samples/s':>14} {'vs filterpy':>12}"
    )
    for name in cases:
        print(
            f"{name:28} {wall[name]:10.0f} {wall[name] / base_w:12.2f} "
            f"{cpu[name]:14.0f} {cpu[name] / base_c:12.2f}"
        )
    ours = ("lean loop", "estimate() batch API", "StiffnessObserver.step")  # the filters
    worst = min(wall[k] for k in ours)
    worst_cpu = min(cpu[k] for k in ours)
    print(
        f"target >= 10000 samples/s per filter: slowest of ours {worst:.0f}/s wall "
        f"({'met' if worst >= 1e4 else 'NOT met'}), {worst_cpu:.0f}/s CPU "
        f"({'met' if worst_cpu >= 1e4 else 'NOT met'})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
