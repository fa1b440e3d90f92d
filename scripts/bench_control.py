"""Benchmark of active isolation: design + evaluation over the workspace, and the closed loop
in the time domain.

Measured in the same run, on one core (BLAS threads pinned to 1):

1. An LQG design at the default configuration plus its evaluation (stability, H2 figures by
   the balanced Lyapunov equation) over 100 configurations (the issue's target: < 10 s),
   against the obvious alternative for the figures: the frequency-domain integral of the
   closed-loop responses on a 2000-point log grid (one complex solve per frequency).
   The passive baseline (the isolator optimiser over the same 100 configurations) is timed
   apart: it is the existing optimiser's cost.
2. A 10 s closed-loop simulation at the controller's 1 kHz sample rate with the nonlinear
   (Pinocchio) plant, and the linear one (issue's target: < 30 s), against
   ``scipy.integrate.solve_ivp`` (RK45) of the continuous linear closed loop over the
   same 10 s; with the time-domain RMS beside the sampled-loop Lyapunov prediction over
   ``--seeds`` records of ``--record`` seconds.

Usage: ``python scripts/bench_control.py [--samples 100] [--seeds 8] [--record 40]``
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def _frequency_figures(loop, names, velocity_psd, points=2000):
    """RMS by the frequency-domain integral on a log grid (the alternative to Lyapunov)."""
    from scipy.integrate import simpson

    freq = np.geomspace(1e-3, 1e4, points)
    c, d = loop.rows(list(names))
    g = np.concatenate([[velocity_psd], loop.noise**2])
    n = loop.A.shape[0]
    vals = np.zeros((len(names), points))
    for i, f in enumerate(freq):
        h = c @ np.linalg.solve(2j * np.pi * f * np.eye(n) - loop.A, loop.B) + d
        vals[:, i] = (np.abs(h) ** 2 * g).sum(axis=1) * f
    return np.sqrt(simpson(vals, x=np.log(freq), axis=1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--record", type=float, default=40.0)
    args = parser.parse_args()

    from platvib.analysis.linear import linearize
    from platvib.apps.control import (
        ActivePlant,
        ControlSettings,
        Weights,
        best_passive,
        evaluate_workspace,
        figures,
        lqg,
    )
    from platvib.apps.control.evaluate import shaped_loop
    from platvib.apps.control.timedomain import sampled_figures, simulate_closed_loop
    from platvib.apps.isolation import sample_configurations
    from platvib.model.spec import load_model

    spec = load_model("paper")
    configs = [("default", spec.configuration("default"))]
    configs += sample_configurations(spec, args.samples - 1)
    settings = ControlSettings(controller="lqr")
    lqg(ActivePlant.from_linear(linearize(spec)).shaped(settings.psd))  # warm-up: imports
    t0 = time.perf_counter()
    passive = best_passive(spec, configs, settings)
    t_passive = time.perf_counter() - t0
    for schedule in ("none", "grid", "observer"):
        t0 = time.perf_counter()
        res = evaluate_workspace(
            spec, ControlSettings(controller="lqr", schedule=schedule), configs, passive=passive
        )
        dt = time.perf_counter() - t0
        w, p = res.worst(), res.passive_worst()
        print(
            f"LQG schedule {schedule:<8}: design + {len(configs)} configurations {dt:6.2f} s; "
            f"stable {res.closed_loop_stable}; worst tool RMS {1e3 * w.tool_rms_m:.4g} mm "
            f"vs passive {1e3 * p.tool_rms_m:.4g} mm ({p.tool_rms_m / w.tool_rms_m:.3g} x) at "
            f"{w.force_rms_n:.4g} N RMS; worse than passive at {len(res.worse_than_passive())}"
        )
    t0 = time.perf_counter()
    res = evaluate_workspace(spec, ControlSettings(controller="skyhook"), configs, passive=passive)
    dt = time.perf_counter() - t0
    w = res.worst()
    print(
        f"skyhook (c = 2 sqrt(k m)) : {dt:6.2f} s; stable {res.closed_loop_stable}; worst tool "
        f"RMS {1e3 * w.tool_rms_m:.4g} mm at {w.force_rms_n:.4g} N RMS"
    )
    print(
        f"passive baseline (isolator optimiser, {len(configs)} configurations): {t_passive:.2f} s"
    )

    # Lyapunov against the frequency integral, per configuration
    lin = linearize(spec)
    shaped = ActivePlant.from_linear(lin).shaped(settings.psd)
    ctrl = lqg(shaped, Weights())
    names = ["tool", "tool_acc", "force:0", "stroke:0"]
    loop = shaped_loop(shaped, ctrl)
    reps = 20
    t0 = time.perf_counter()
    for _ in range(reps):
        ok, fig = figures(shaped, ctrl)
    t_lyap = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    alt = _frequency_figures(loop, names, shaped.velocity_psd)
    t_freq = time.perf_counter() - t0
    print(
        f"figures at one configuration: Lyapunov {1e3 * t_lyap:.2f} ms, frequency integral "
        f"(2000 points) {1e3 * t_freq:.1f} ms: {t_freq / t_lyap:.0f} x; tool RMS "
        f"{fig.tool_rms_m:.6g} vs {alt[0]:.6g} m (the grid's error)"
    )

    # time domain
    predicted = sampled_figures(shaped, ctrl)
    for linear in (False, True):
        t0 = time.perf_counter()
        sim = simulate_closed_loop(shaped, ctrl, 10.0, linear=linear, predicted=predicted)
        dt = time.perf_counter() - t0
        print(
            f"10 s closed loop at 1 kHz ({'linear' if linear else 'nonlinear'}): {dt:.2f} s; "
            f"tool RMS {1e3 * sim.figures.tool_rms_m:.4g} mm"
        )
    from scipy.integrate import solve_ivp

    from platvib.apps.control.timedomain import floor_profile

    profile = floor_profile(shaped, 10.0, 4000.0)
    from platvib.apps.control.evaluate import core_loop

    cl = core_loop(shaped.core, ctrl)
    b = cl.B[:, :3]
    t0 = time.perf_counter()
    solve_ivp(lambda t, s: cl.A @ s + b @ profile(t), (0, 10.0), np.zeros(cl.A.shape[0]))
    t_ivp = time.perf_counter() - t0
    print(f"solve_ivp (RK45) of the continuous linear closed loop, 10 s: {t_ivp:.2f} s")
    ratios = []
    for seed in range(args.seeds):
        sim = simulate_closed_loop(shaped, ctrl, args.record, seed=seed, linear=True)
        ratios.append(sim.figures.tool_rms_m / predicted.tool_rms_m)
    ratios = np.array(ratios)
    nl = simulate_closed_loop(shaped, ctrl, args.record, seed=0)
    ln = simulate_closed_loop(shaped, ctrl, args.record, seed=0, linear=True)
    print(
        f"time-domain tool RMS / sampled-loop prediction over {args.seeds} x {args.record:g} s: "
        f"mean {ratios.mean():.4f}, spread {ratios.std():.4f} (pooled "
        f"{np.sqrt(np.mean(ratios**2)):.4f}); nonlinear / linear on one floor path "
        f"{nl.figures.tool_rms_m / ln.figures.tool_rms_m:.6f}; sampled / continuous "
        f"prediction {predicted.tool_rms_m / fig.tool_rms_m:.4f}"
    )


if __name__ == "__main__":
    main()
