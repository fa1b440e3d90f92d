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

- ``--campaign RUNS``: issue 24 item 1. RUNS seeds of the issue's record (m 2, b 12, k 8000,
  1 kHz, 20 s, noise 1e-3 of RMS) for each of a white and a band-limited force (to 3 f_n),
  DAC-held (scipy's exact zero-order hold) and continuous (the analytic response to a
  multisine), made by tests/estimation_records.py (scipy alone); the frequency fit with the
  hold the record chooses (what the default reports whenever it answers): acceptance rate,
  the hold chosen, and the coverage of the truth within 3 sigma (per parameter; nominal
  99.73 %). With ``--changes`` the records go through ``estimate_record(method="frequency")``
  (the default's answer without the EKF beside it), which also counts the change points
  found on these constant records (false alarms).

Usage: ``python scripts/bench_estimation.py [--repeat 3] [--samples 10001]``.
Prints best-of-``repeat`` rates by wall clock and by process CPU time (the latter is what
one filter costs on a core of its own, when other jobs share the machine) and the ratios
to the filterpy loop.

Consistency and tracking with the *default* settings, on records from continuous-time truth
(:mod:`platvib.apps.estimation.truth`; no inverse crime):

- ``--nees RUNS``: mean NEES of the parameter states over RUNS analytic multisine records
  (1.5 s at 1 kHz, k 1e4 N/m, b 10 N s/m, m 1 kg, noise 1e-3 of RMS, seeds 0..RUNS-1),
  bands 2-100 Hz and 2-400 Hz, against the 95 % chi-square bounds;
- ``--step``: a 20 % step in k at 5 s of a 10 s RK4 record (k/m 1e2, 1e4, 1e6 under a
  multisine to 0.4 f_s, and 1e4 under a chirp): how long after the step the estimate stays
  within 2 %.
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


def nees(runs: int) -> None:
    """Mean NEES with the default settings on truth records (module docstring)."""
    from scipy.stats import chi2

    from platvib.apps.estimation.truth import multisine_record

    k, b, m = 1e4, 10.0, 1.0
    lo, hi = chi2.ppf([0.025, 0.975], 3 * runs) / runs
    for top in (100.0, 400.0):
        values = []
        for seed in range(runs):
            t, f, y = multisine_record(m, b, k, duration=1.5, band=(2.0, top), seed=seed)
            values.append(estimate(t, f, y).nees(m, b, k))
        mean = float(np.mean(values))
        inside = "inside" if lo < mean < hi else "OUTSIDE"
        print(
            f"mean NEES over {runs} runs, multisine 2-{top:g} Hz: {mean:.3f} "
            f"(95 % bounds [{lo:.2f}, {hi:.2f}]: {inside})"
        )


def _multisine_force(k, band, seed, lines=200):
    from platvib.apps.estimation.truth import multisine_lines

    w, c = multisine_lines(np.random.default_rng(seed), band, lines)

    def force(t):
        t = np.asarray(t, dtype=float)
        out = np.zeros(t.shape)
        for i in range(0, lines, 50):
            out += (np.exp(1j * np.outer(t, w[i : i + 50])) @ c[i : i + 50]).real
        return k * 1e-3 * out

    return force


def step() -> None:
    """20 % step in k tracked with the default settings on RK4 truth records."""
    from platvib.apps.estimation.truth import linear_chirp, rk4_record

    for kom, kind in ((1e2, "multisine"), (1e4, "multisine"), (1e6, "multisine"), (1e4, "chirp")):
        k, m = kom, 1.0
        b = 2 * 0.05 * np.sqrt(k * m)
        fn = np.sqrt(kom) / (2 * np.pi)
        if kind == "multisine":
            force = _multisine_force(k, (max(fn / 5, 0.2), 400.0), 3)
        else:
            force = linear_chirp(fn / 5, min(4 * fn, 250.0), 10.0, k * 1e-3)
        t, f, y = rk4_record(m, b, k, force, duration=10.0, k_step=(5.0, 1.2), seed=3)
        r = estimate(t, f, y, check=False)
        true = np.where(t >= 5.0, 1.2 * k, k)
        err = np.abs(r.values["stiffness"] / true - 1)
        bad = np.flatnonzero((err >= 0.02) & (t >= 5.0))
        within = float(t[bad[-1]] - 5.0) if bad.size else 0.0
        z = (r.final.stiffness - 1.2 * k) / r.final.std["stiffness"]
        print(
            f"k/m {kom:7.0e} {kind:9}: within 2 % from {within:.3f} s after the step "
            f"(target 2 s); final error {100 * err[-1]:.4f} % ({z:+.2f} sigma)"
        )


def campaign(runs: int, duration: float, changes: bool = False) -> None:
    """Acceptance and coverage on records made by scipy alone (module docstring)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from estimation_records import record

    from platvib.errors import EstimationError

    truth = {"stiffness": 8000.0, "damping": 12.0, "mass": 2.0}
    print(f"item 1 campaign: {runs} seeds per case, {duration:g} s records, 3-sigma coverage")
    print(f"{'case':24} {'accepted':>9} {'hold':>22} {'k':>7} {'b':>7} {'m':>7} {'all':>7}")
    for force in ("white", "band"):
        for hold in ("dac", "continuous"):
            ok, holds, inside, joint, refused = 0, {}, dict.fromkeys(truth, 0), 0, []
            false_changes = 0
            for seed in range(runs):
                t, f, y = record(force=force, hold=hold, seed=seed, duration=duration)
                try:
                    if changes:  # the default's path without the EKF: with the change test
                        ff = estimate_record(t, f, y, method="frequency")
                        false_changes += bool(ff.change_points)
                    else:
                        ff = frequency_fit(t, f, y)
                except EstimationError as exc:
                    refused.append((seed, exc.message[:100]))
                    continue
                ok += 1
                holds[ff.hold] = holds.get(ff.hold, 0) + 1
                z = {n: abs(ff.values[n] - v) / ff.std[n] for n, v in truth.items()}
                for n in truth:
                    inside[n] += z[n] < 3.0
                joint += max(z.values()) < 3.0
            hs = ",".join(f"{h} {c}" for h, c in sorted(holds.items()))
            cov = " ".join(f"{100 * inside[n] / max(ok, 1):6.1f}%" for n in truth)
            print(
                f"{force + ' ' + hold:24} {ok:4d}/{runs:<4d} {hs:>22} {cov} "
                f"{100 * joint / max(ok, 1):6.1f}%"
            )
            if changes:
                print(f"    change points found on these constant records: {false_changes}")
            for seed, why in refused:
                print(f"    seed {seed} refused: {why}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--samples", type=int, default=10001)
    parser.add_argument("--nees", type=int, default=0, metavar="RUNS", help="NEES runs (0: no)")
    parser.add_argument("--step", action="store_true", help="measure the step tracking")
    parser.add_argument("--no-speed", action="store_true", help="skip the speed benchmark")
    parser.add_argument(
        "--campaign", type=int, default=0, metavar="RUNS", help="item 1 campaign (0: no)"
    )
    parser.add_argument("--duration", type=float, default=20.0, help="campaign record [s]")
    parser.add_argument(
        "--changes", action="store_true", help="campaign through estimate_record (change test)"
    )
    args = parser.parse_args(argv)
    if args.campaign:
        campaign(args.campaign, args.duration, args.changes)
    if args.nees:
        nees(args.nees)
    if args.step:
        step()
    if args.no_speed:
        return 0
    n = args.samples
    data = simulate(mass=1.0, stiffness=1e4, duration=(n - 1) / 1000.0, rate_hz=1000.0, seed=0)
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
