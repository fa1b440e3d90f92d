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

3. The semi-active (clipped skyhook) damper over the workspace by statistical linearisation
   (design + 100 configurations), against the time-domain simulation of the clipped law
   (the alternative, ``--record`` seconds per configuration): the accuracy on a few
   configurations and two damper ranges, and the time per configuration of each.
4. The skyhook on the platform accelerometer (leaky integrator) against the ideal one.
5. The discrete-time LQG (``dlqr`` + the current estimator on the sampled plant) against the
   Tustin implementation of the continuous LQG, at two force weights.
6. The moving arm in the nonlinear simulator (theta3 -0.5, theta4 +0.25 rad, the tool
   travels 0.22 m): the vibration part's RMS against the time average of the frozen-pose
   sampled-loop RMS^2 over ``--seeds`` records, and the nonlinear / frozen-time linear ratio
   on one floor path; the time of a 10 s moving record; the observer schedule's tracking.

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
    discrete_lqg(shaped, args.record, spec, configs)
    semi_active(spec, configs, passive, args.record)
    measured_skyhook(spec)
    moving_arm(spec, args.seeds, args.record)


def discrete_lqg(shaped, record_s: float, spec=None, configs=()) -> None:
    """The discrete-time LQG against the Tustin implementation of the continuous one."""
    from platvib.apps.control import Weights, figures, lqg
    from platvib.apps.control.designs import passive_references
    from platvib.apps.control.discrete import dlqg
    from platvib.apps.control.timedomain import sampled_figures, simulate_closed_loop

    ref = passive_references(shaped)
    for weight in (1.0, 0.01):
        w = Weights(force=weight)
        cont = lqg(shaped, w, ref)
        t0 = time.perf_counter()
        disc = dlqg(shaped, w, ref)
        dt = time.perf_counter() - t0
        ideal = figures(shaped, cont)[1]
        tus, dis = sampled_figures(shaped, cont), sampled_figures(shaped, disc)
        sims = [simulate_closed_loop(shaped, disc, record_s, seed=s, linear=True) for s in range(4)]
        ratio = np.sqrt(np.mean([x.figures.tool_rms_m**2 for x in sims])) / dis.tool_rms_m
        sat = max(x.saturated_fraction for x in sims)
        print(
            f"R = {weight:g}: continuous LQG {1e3 * ideal.tool_rms_m:.4g} mm, at 1 kHz by "
            f"Tustin {1e3 * tus.tool_rms_m:.4g} mm ({tus.force_rms_n:.4g} N), discrete LQG "
            f"{1e3 * dis.tool_rms_m:.4g} mm ({dis.force_rms_n:.4g} N; design {1e3 * dt:.0f} ms); "
            f"time domain / prediction {ratio:.3f} over 4 x {record_s:g} s (saturated <= "
            f"{100 * sat:.2g} %)"
        )
    if configs:  # the R = 1 designs from the design point, sampled loops over the workspace
        from platvib.analysis.linear import linearize
        from platvib.apps.control import ActivePlant

        w = Weights(force=1.0)
        cont, disc = lqg(shaped, w, ref), dlqg(shaped, w, ref)
        worst = {"tustin": 0.0, "discrete": 0.0}
        for _, q in configs:
            sh = ActivePlant.from_linear(linearize(spec, q)).shaped(_psd())
            for key, c in (("tustin", cont), ("discrete", disc)):
                fig = sampled_figures(sh, c)
                worst[key] = max(worst[key], np.inf if fig is None else fig.tool_rms_m)
        print(
            f"worst sampled tool RMS over {len(configs)} configurations (R = 1, fixed design): "
            f"Tustin {1e3 * worst['tustin']:.4g} mm, discrete LQG {1e3 * worst['discrete']:.4g} mm"
        )


def _psd():
    from platvib.apps.control import ControlSettings

    return ControlSettings().psd


def semi_active(spec, configs, passive, record_s: float) -> None:
    """Statistical linearisation against the time domain, and its speed over the workspace."""
    from platvib.analysis.linear import linearize
    from platvib.apps.control import (
        ActivePlant,
        ClippedSkyhook,
        ControlSettings,
        evaluate_workspace,
    )
    from platvib.apps.control.semiactive import equivalent_damper
    from platvib.apps.control.timedomain import simulate_closed_loop
    from platvib.apps.control.workspace import _default_skyhook

    for rng in ((0.0, np.inf), (200.0, 3000.0)):
        st = ControlSettings(controller="semi-active", semi_active_range=rng)
        t0 = time.perf_counter()
        res = evaluate_workspace(spec, st, configs, passive=passive)
        dt = time.perf_counter() - t0
        w, p = res.worst(), res.passive_worst()
        print(
            f"semi-active c in {rng}: design + {len(configs)} configurations {dt:.2f} s "
            f"(statistical linearisation); worst tool RMS {1e3 * w.tool_rms_m:.4g} mm vs passive "
            f"{1e3 * p.tool_rms_m:.4g} mm ({p.tool_rms_m / w.tool_rms_m:.3g} x) at "
            f"{w.force_rms_n:.4g} N RMS (upper estimate)"
        )
    tool_err, force_hi, force_lo, t_sl, t_td = [], [], [], [], []
    for _, q in configs[:4]:
        core = ActivePlant.from_linear(linearize(spec, q))
        shaped = core.shaped(ControlSettings().psd)
        for rng in ((0.0, np.inf), (200.0, 3000.0)):
            law = ClippedSkyhook(_default_skyhook(core), *rng)
            t0 = time.perf_counter()
            eq = equivalent_damper(shaped, law)
            t_sl.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            sims = [
                simulate_closed_loop(shaped, law, record_s, seed=s, linear=True, settle_s=1.0)
                for s in range(3)
            ]
            t_td.append((time.perf_counter() - t0) / 3)
            tool = np.sqrt(np.mean([x.figures.tool_rms_m**2 for x in sims]))
            force = np.sqrt(np.mean([x.figures.force_rms_n**2 for x in sims]))
            tool_err.append(eq.figures.tool_rms_m / tool - 1)
            force_hi.append(eq.figures.force_rms_n / force - 1)
            force_lo.append(eq.force_rms_lower_n / force - 1)
    tool_err = np.array(tool_err)
    print(
        f"statistical linearisation vs time domain (4 configurations x 2 ranges, 3 x "
        f"{record_s:g} s each): tool RMS error mean {100 * tool_err.mean():+.2f} %, worst "
        f"{100 * np.abs(tool_err).max():.2f} %; force upper estimate "
        f"{100 * np.mean(force_hi):+.1f} %, lower {100 * np.mean(force_lo):+.1f} %; "
        f"{1e3 * np.mean(t_sl):.0f} ms vs {np.mean(t_td):.2f} s per configuration "
        f"({np.mean(t_td) / np.mean(t_sl):.0f} x)"
    )


def measured_skyhook(spec) -> None:
    """The skyhook on the accelerometer (leaky integrator) against the ideal velocity."""
    from platvib.analysis.linear import linearize
    from platvib.apps.control import ActivePlant, ControlSettings, figures, skyhook
    from platvib.apps.control.workspace import _default_skyhook

    core = ActivePlant.from_linear(linearize(spec))
    shaped = core.shaped(ControlSettings().psd)
    c = _default_skyhook(core)
    ideal = figures(shaped, skyhook(core, c))[1].tool_rms_m
    parts = []
    for leak in (0.03, 0.1, 0.3, 1.0):
        fig = figures(shaped, skyhook(core, c, "accelerometer", leak))[1]
        parts.append(f"{leak:g} Hz {100 * (fig.tool_rms_m / ideal - 1):+.1f} %")
    print(f"skyhook on the accelerometer vs ideal velocity (tool RMS), leak: {', '.join(parts)}")


def moving_arm(spec, seeds: int, record_s: float) -> None:
    """The nonlinear moving arm against the linear prediction along the path."""
    from platvib.apps.control import ControlSettings
    from platvib.apps.control.motion import simulate_moving_arm

    q0 = np.array(spec.configuration("default"))
    q1 = q0.copy()
    q1[2] -= 0.5
    q1[3] += 0.25
    t0 = time.perf_counter()
    rec = simulate_moving_arm(spec, ControlSettings(), q0, q1, 10.0, knots=10)
    dt = time.perf_counter() - t0
    print(
        f"moving arm, nonlinear, 10 s at 1 kHz (two runs: floor and still floor): {dt:.2f} s; "
        f"motion-induced tool deviation peak {1e6 * rec.to_dict()['motion_induced_peak_m']:.3g} um"
    )
    ratios = []
    for seed in range(seeds):
        rec = simulate_moving_arm(spec, ControlSettings(), q0, q1, record_s, knots=10, seed=seed)
        ratios.append(rec.to_dict()["tool_rms_over_predicted"])
    last = seeds - 1
    lin = simulate_moving_arm(
        spec, ControlSettings(), q0, q1, record_s, knots=10, seed=last, linear=True
    )
    ratios = np.array(ratios)
    same = rec.simulation.figures.tool_rms_m / lin.simulation.figures.tool_rms_m
    print(
        f"moving arm, nonlinear vibration RMS / linear prediction along the path over {seeds} x "
        f"{record_s:g} s: mean {ratios.mean():.4f}, spread {ratios.std():.4f}; nonlinear / "
        f"frozen-time linear on one floor path {same:.5f}"
    )
    q1 = q0.copy()
    q1[2] -= 1.0
    for linear in (True, False):
        rec = simulate_moving_arm(
            spec, ControlSettings(schedule="observer"), q0, q1, 12.0, knots=6, linear=linear
        )
        obs = rec.to_dict()["observer"]
        print(
            f"observer schedule ({'linear' if linear else 'nonlinear'}, theta3 -1 rad in 10 s): "
            f"worst tracking error {100 * obs['worst_relative_error']:.1f} %, final estimate "
            f"{obs['final_estimate_hz']:.4g} Hz, probe {obs['probe_torque_rms_n_m']:.3g} N m "
            f"RMS, tool RMS on a still floor {1e3 * obs['still_floor_tool_rms_m']:.3g} mm vs "
            f"the vibration {1e3 * rec.simulation.figures.tool_rms_m:.3g} mm"
        )


if __name__ == "__main__":
    main()
