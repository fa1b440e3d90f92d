"""``platvib verify``: sinestream time-domain check of the analytic frequency response.

For each frequency of the analytic response's grid (default 100 points, 1-100 Hz, the
seed paper's Fig. 3) the full nonlinear dynamics (Pinocchio) is driven by a ramped sine
of the input DOF, left to settle for as long as the slowest mode needs to decay, and
the first harmonic of each output is taken by a DFT over whole periods. The largest
deviation from the analytic response where |H| exceeds 1 % of its peak is reported,
with a plot of both. A large ``--amplitude`` shows where linearity ends (harmonics,
shift of the peak).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from platvib.cli.common import (
    add_frequency_args,
    add_html_arg,
    add_model_args,
    emit_json,
    info,
    load,
    write_html,
)

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser(
        "verify",
        help="sinestream time-domain check of the analytic response",
        description=__doc__,
    )
    add_model_args(p)
    p.add_argument(
        "--output",
        action="append",
        metavar="NAME",
        help="output to check, repeatable (default: the last joint and ee_z)",
    )
    add_frequency_args(p)
    p.add_argument(
        "--amplitude",
        type=float,
        default=1e-5,
        metavar="M",
        help="input displacement amplitude [m] (default 1e-5; large values show the nonlinearity)",
    )
    p.add_argument(
        "--linear",
        action="store_true",
        help="simulate the linear model (exact discretisation) instead of the nonlinear dynamics",
    )
    p.add_argument(
        "--steps-per-period", type=int, default=32, help="integration steps per input period"
    )
    p.add_argument("--max-step", type=float, default=2e-3, help="largest step [s] (default 2e-3)")
    p.add_argument(
        "--settle-tol",
        type=float,
        default=1e-3,
        help="decay of the slowest mode before estimating (default 1e-3)",
    )
    p.add_argument("--periods", type=int, default=4, help="estimation periods (default 4)")
    p.add_argument("--ramp-periods", type=float, default=2.0, help="periods of the amplitude ramp")
    p.add_argument(
        "--threshold",
        type=float,
        default=0.01,
        help="compare where |H| > threshold * peak (default 0.01)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png|svg|pdf",
        default=None,
        help="plot of both responses (default platvib-out/verify_<model>_<variant>.png)",
    )
    p.add_argument("--no-plot", action="store_true", help="write no plot")
    add_html_arg(p)
    p.set_defaults(func=run)


def _check_flags(args) -> None:
    """Every numeric flag in its range, before anything is loaded (ArgumentError)."""
    import math

    from platvib.errors import ArgumentError

    def need(ok: bool, flag: str, what: str, value) -> None:
        if not ok:
            raise ArgumentError(f"must be {what}, got {value!r}", field=flag)

    finite = math.isfinite
    a = args.amplitude
    need(finite(a) and a > 0, "--amplitude", "a finite number > 0 [m]", a)
    m = args.max_step
    need(finite(m) and m > 0, "--max-step", "a finite number > 0 [s]", m)
    need(args.steps_per_period >= 8, "--steps-per-period", "an integer >= 8", args.steps_per_period)
    need(args.periods >= 1, "--periods", "an integer >= 1", args.periods)
    r = args.ramp_periods
    need(finite(r) and r >= 0, "--ramp-periods", "a finite number >= 0", r)
    need(0 < args.settle_tol < 1, "--settle-tol", "in (0, 1)", args.settle_tol)
    need(0 <= args.threshold < 1, "--threshold", "in [0, 1)", args.threshold)


def _check_budget(args, freq, sim, outputs):
    """Refuse, before simulating, a plan beyond the step budget or one run's memory.

    Returns:
        The integration steps of each frequency.
    """
    from platvib.apps.simulate import MAX_SINESTREAM_STEPS, settling_time, sinestream_steps
    from platvib.errors import ArgumentError

    per_period, _, steps = sinestream_steps(
        freq,
        settling_time(sim, args.settle_tol),
        steps_per_period=args.steps_per_period,
        max_step_s=args.max_step,
        ramp_periods=args.ramp_periods,
        estimation_periods=args.periods,
    )
    total = float(steps.sum())
    if not total <= MAX_SINESTREAM_STEPS:
        raise ArgumentError(
            f"{total:.3g} integration steps over {freq.size} frequencies exceed the budget "
            f"{MAX_SINESTREAM_STEPS:.3g}: lower --fmax, fewer --points or a larger --settle-tol "
            "(or --max-step)",
            field="--fmax/--points/--settle-tol",
        )
    cap = sim.max_steps(len(outputs))
    worst = int(steps.argmax())
    if not float(steps[worst]) <= cap:
        # short periods: the settling takes many periods; long ones: --max-step sets the steps
        if per_period[worst] > args.steps_per_period:
            fix, flags = "a higher --fmin or a larger --max-step", "--fmin/--max-step"
        else:
            fix, flags = "a lower --fmax or a larger --settle-tol", "--fmax/--settle-tol"
        raise ArgumentError(
            f"{float(steps[worst]):.3g} steps at {freq[worst]:g} Hz exceed one run's {cap:.3g} "
            f"(~1 GB of arrays): {fix}",
            field=flags,
        )
    return steps


class Progress:
    """A line on stderr every ``interval_s`` seconds while a sinestream runs.

    Args:
        work: Work of each frequency (its integration steps), for the time left; None:
            equal shares.
        interval_s: Least time between two lines [s].
        stream: Where to write (default ``sys.stderr``).
    """

    def __init__(self, work=None, interval_s: float = 3.0, stream=None):
        self.work = None if work is None else [float(w) for w in work]
        self.interval_s = float(interval_s)
        self.stream = stream if stream is not None else sys.stderr
        self.started = time.perf_counter()
        self.last = self.started

    def __call__(self, done: int, total: int, frequency_hz: float) -> None:
        """Report ``done`` of ``total`` frequencies (the last one at ``frequency_hz`` [Hz])."""
        now = time.perf_counter()
        if now - self.last < self.interval_s or done == total:
            return
        self.last = now
        spent = now - self.started
        share = done / total if self.work is None else sum(self.work[:done]) / sum(self.work)
        left = spent * (1.0 - share) / max(share, 1e-12)
        print(
            f"verify: {done}/{total} frequencies (up to {frequency_hz:.4g} Hz), "
            f"{spent:.0f} s, about {left:.0f} s left",
            file=self.stream,
            flush=True,
        )


def run(args) -> int:
    from platvib.analysis.frf import frequency_grid, frf
    from platvib.analysis.linear import linearize
    from platvib.apps.simulate import Simulator, settling_time, sinestream
    from platvib.errors import UnstableError

    _check_flags(args)
    freq = frequency_grid(args.fmin, args.fmax, args.points, args.log)
    spec, q = load(args)
    lin = linearize(spec, q)
    outputs = tuple(args.output) if args.output else (spec.joint_names[-1], "ee_z")
    analytic = frf(lin, outputs, freq)
    sim = Simulator(lin)
    work = _check_budget(args, freq, sim, outputs)
    try:
        est = sinestream(
            lin,
            freq,
            outputs=outputs,
            amplitude_m=args.amplitude,
            linear=args.linear,
            steps_per_period=args.steps_per_period,
            max_step_s=args.max_step,
            ramp_periods=args.ramp_periods,
            estimation_periods=args.periods,
            settle_tolerance=args.settle_tol,
            simulator=sim,
            progress=None if args.json else Progress(work),
        )
    except UnstableError as exc:
        if exc.field != "step_s":
            raise
        raise UnstableError(
            "the simulation diverged: a smaller --amplitude, a smaller --max-step or more "
            "--steps-per-period",
            field="--amplitude",
        ) from None
    cmp = est.compare(analytic, threshold=args.threshold)
    plot = None
    if not args.no_plot:
        from platvib.plot import sinestream_check

        plot = args.plot or str(Path("platvib-out") / f"verify_{spec.name}_{lin.variant}.png")
        sinestream_check(
            analytic,
            est,
            path=plot,
            title=(
                f"{spec.name} ({lin.variant}): sinestream "
                f"({'linear' if args.linear else 'nonlinear'}, {args.amplitude:g} m) vs analytic"
            ),
        )
        info(args, f"wrote {plot}")
    doc = {
        "frequencies": int(freq.size),
        "max_rel_error": cmp["max_rel_error"],
        "max_phase_error_deg": cmp["max_phase_error_deg"],
        "amplitude_m": float(args.amplitude),
        "seconds": est.seconds,
        "model": spec.name,
        "variant": lin.variant,
        "input": lin.input_name,
        "simulation": "linear" if args.linear else "nonlinear",
        "settling_time_s": settling_time(sim, args.settle_tol),
        "slowest_decay_per_s": sim.slowest_decay,
        "outputs": cmp["per_output"],
        "plot": plot,
    }
    write_html(args, "verify_report", spec, q, doc, analytic, est)
    if args.json:
        emit_json(doc)
        return 0
    _print_text(args, doc, cmp, freq, sim, est)
    return 0


def _print_text(args, doc: dict, cmp: dict, freq, sim, est) -> None:
    """The human-readable table of :func:`run`."""
    print(
        f"{doc['model']} ({doc['variant']}), input {doc['input']}, {freq.size} frequencies "
        f"{freq[0]:g}-{freq[-1]:g} Hz, amplitude {args.amplitude:g} m, "
        f"{'linear' if args.linear else 'nonlinear'} simulation: {est.seconds:.1f} s"
    )
    print(
        f"settling from the slowest decay {sim.slowest_decay:.3g} 1/s to {args.settle_tol:g}: "
        f"{doc['settling_time_s']:.3g} s"
    )
    print(
        f"{'output':>8} {'|dH|/|H|':>10} {'phase [deg]':>12} {'points':>7} "
        f"{'peak [Hz] true/grid':>19} {'max harm.':>10}"
    )
    for name, p in cmp["per_output"].items():
        print(
            f"{name:>8} {p['max_rel_error']:10.3g} {p['max_phase_error_deg']:12.3g} "
            f"{p['compared']:7d} {p['peak_hz_analytic']:9.5g}/{p['peak_hz_simulated_grid']:<9.4g} "
            f"{p['max_harmonic_ratio']:10.3g}"
        )
    print(
        f"largest deviation where |H| > {args.threshold:g} of its peak: "
        f"{cmp['max_rel_error']:.3g} in magnitude, {cmp['max_phase_error_deg']:.3g} deg in phase"
    )
    print(
        "(peak: the analytic response's true maximum / the grid frequency where the simulated "
        "|H| is largest: the simulation is known only on the grid)"
    )
