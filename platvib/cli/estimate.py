"""``platvib estimate``: the EKF stiffness observer (impedance of force and position).

``platvib estimate DATA.csv`` reads a CSV with a header (columns t [s], f [N], y [m] by
default) and prints k, b, m, the natural frequency and the damping ratio with standard
deviations. ``--method auto`` (default) fits the whole record in the frequency domain and runs
the EKF beside it, compares them and reports the frequency fit (checked across its band);
``--method ekf`` or ``frequency`` runs one. ``--hold`` says how the force behaves between
samples (``band-limited``, ``zoh`` for a DAC, ``foh``); by default the record's residuals
choose. ``platvib estimate --demo`` simulates a 1-DOF system under a chirp or random
force with sensor noise, prints truth beside estimate and writes a convergence plot.
``platvib estimate --joint theta2 [--model paper] [--config NAME | --q ...]`` estimates the
effective stiffness at one joint of a model from a chirp torque applied to the coupled
linear model (all free DOFs free) and the joint's simulated deflection, and compares it
with the model's prediction: the best 1-DOF fit of that response (near the dominant
coupled mode), beside the dominant mode and the locked-joint values.
"""

from __future__ import annotations

from platvib.cli.common import add_deprecated, add_model_args, emit_json, info, load

__all__ = ["register", "run"]

_ROWS = (
    ("stiffness", "stiffness k [N/m]"),
    ("damping", "damping b [N s/m]"),
    ("mass", "mass m [kg]"),
    ("natural_frequency_hz", "natural frequency [Hz]"),
    ("damping_ratio", "damping ratio [-]"),
)


def register(sub) -> None:
    p = sub.add_parser(
        "estimate",
        help="EKF stiffness observer from measured force and position (or --demo)",
        description=__doc__,
    )
    p.add_argument("data", nargs="?", metavar="DATA.csv", help="CSV with a header row")
    p.add_argument("--demo", action="store_true", help="simulate a 1-DOF system and estimate")
    p.add_argument("--time", default="t", metavar="NAME", help="time column [s] (default t)")
    p.add_argument("--force", default="f", metavar="NAME", help="force column [N] (default f)")
    p.add_argument(
        "--position", default="y", metavar="NAME", help="position column [m] (default y)"
    )
    p.add_argument("--plot", metavar="FILE.png|svg|pdf", help="write the convergence plot here")
    p.add_argument(
        "--out",
        metavar="DIR",
        default="platvib-out",
        help="directory of the demo's plot (default platvib-out/)",
    )
    p.add_argument(
        "--method",
        choices=("auto", "ekf", "frequency"),
        default="auto",
        help="estimator: the frequency-domain fit of the whole record, the EKF, or auto "
        "(default: both, compared; the checked frequency fit is reported)",
    )
    p.add_argument(
        "--hold",
        choices=("auto", "band-limited", "zoh", "foh"),
        default="auto",
        help="the force between samples: band-limited (smooth), zoh (held by a DAC), foh "
        "(linear); default auto: chosen by the record's residuals",
    )
    g = p.add_argument_group("observer tuning (defaults need none)")
    g.add_argument(
        "--position-noise", type=float, metavar="M", help="position noise std [m] (default: found)"
    )
    g.add_argument(
        "--force-noise", type=float, default=0.0, metavar="N", help="force noise std [N]"
    )
    g.add_argument(
        "--drift",
        type=float,
        default=None,
        metavar="RATE",
        help="parameter random walk [1/sqrt(s)], relative (default 0: constant between the "
        "changes the observer detects)",
    )
    g.add_argument("--backend", choices=("lean", "filterpy"), default="lean")
    d = p.add_argument_group("demo")
    d.add_argument("--stiffness", type=float, default=1.0e4, help="true k [N/m] (default 1e4)")
    d.add_argument("--mass", type=float, default=1.0, help="true m [kg] (default 1)")
    d.add_argument("--damping-ratio", type=float, default=0.05, help="true zeta (default 0.05)")
    d.add_argument("--duration", type=float, default=10.0, help="[s] (default 10)")
    d.add_argument("--rate", type=float, default=1000.0, help="sample rate [Hz] (default 1000)")
    d.add_argument("--excitation", choices=("chirp", "random"), default="chirp")
    d.add_argument(
        "--noise", type=float, default=1e-3, help="position noise relative to RMS (default 1e-3)"
    )
    d.add_argument("--step", type=float, metavar="FRACTION", help="change k by this half-way")
    d.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    j = p.add_argument_group("arm joint")
    j.add_argument("--joint", metavar="NAME", help="estimate at this joint (free DOF) of MODEL")
    add_deprecated(j, "--model", "MODEL (the first argument, as in every command)", dest="model",
                   default="paper", metavar="MODEL")  # fmt: skip
    add_model_args(j, model=False)
    p.set_defaults(func=run)


def run(args) -> int:
    import math

    import numpy as np

    from platvib.apps.estimation import ObserverSettings, estimate_record, load_csv, simulate
    from platvib.errors import ArgumentError

    settings = ObserverSettings(
        position_noise=args.position_noise,
        force_noise=args.force_noise,
        drift=args.drift or 0.0,
        # a joint's coupled response is not a 1-DOF one: that is no change to detect
        change_threshold=math.inf if args.joint else ObserverSettings.change_threshold,
        backend=args.backend,
        # a joint's simulated torque is linear between samples; a record's hold is chosen below
        hold="foh" if args.joint and args.hold == "auto" else _ekf_hold(args.hold),
    )
    truth = None
    if args.joint:
        _joint_model(args)
        return _joint(args, settings)
    if args.demo:
        if args.data:
            raise ArgumentError("give DATA.csv or --demo, not both", field="--demo")
        from platvib.apps.estimation.synthetic import _check_samples

        _check_samples(args.duration, args.rate, names=("--duration", "--rate"))
        data = simulate(
            mass=args.mass,
            stiffness=args.stiffness,
            damping_ratio=args.damping_ratio,
            duration=args.duration,
            rate_hz=args.rate,
            excitation=args.excitation,
            noise=args.noise,
            stiffness_step=args.step,
            seed=args.seed,
        )
        source = f"demo ({args.excitation} force, noise {args.noise:g} of RMS)"
        t, f, y = data.time, data.force, data.position
        truth = data
        file = None
        names = ("t", "f", "y")
    else:
        if not args.data:
            raise ArgumentError("give a DATA.csv file or --demo", field="DATA.csv")
        t, f, y = load_csv(args.data, time=args.time, force=args.force, position=args.position)
        source = args.data
        file = args.data
        names = (args.time, args.force, args.position)
    if args.plot and args.method == "frequency":
        raise ArgumentError("--plot draws the EKF's convergence: not with --method frequency")
    with np.errstate(all="ignore"):
        rec = estimate_record(
            t, f, y, method=args.method, hold=args.hold, settings=settings, file=file, names=names
        )
    plot = args.plot
    if args.demo and not plot and rec.ekf is not None:
        from pathlib import Path

        plot = str(Path(args.out) / "estimate-demo.png")
    if plot and rec.ekf is not None:
        from platvib.plot import convergence

        convergence(rec.ekf, truth, path=plot, title=f"stiffness observer: {source}")
        info(args, f"wrote {plot}")
    if args.json:
        doc = rec.to_dict()
        if truth is not None:
            doc["truth"] = truth.truth()
        if plot and rec.ekf is not None:
            doc["plot"] = plot
        emit_json(doc)
        return 0
    _print(rec, source, truth)
    return 0


def _ekf_hold(hold: str) -> str:
    return "band-limited" if hold == "auto" else hold


def _print(rec, source: str, truth) -> None:
    """The human-readable report of a record's estimate."""
    line = f"{source}: {rec.samples} samples; {rec.method} estimate ({rec.hold} hold)"
    if rec.ekf is not None:
        line += (
            f"; EKF position noise {rec.ekf.position_noise:.3g} m, mean NIS {rec.ekf.final.nis:.3g}"
        )
    print(line)
    head = f"{'':24} {'estimate':>13} {'std':>11}"
    other = rec.ekf if rec.method == "frequency" else None
    if other is not None:
        head += f" {'EKF':>13} {'sigma':>7}"
    if truth is not None:
        head += f" {'truth':>13} {'error':>9}"
    print(head)
    tv = truth.truth() if truth is not None else {}
    for name, label in _ROWS:
        v = rec.values[name]
        row = f"{label:24} {v:13.6g} {rec.std[name]:11.3g}"
        if other is not None:
            row += f" {getattr(other.final, name):13.6g} {rec.agreement[name]:+7.2f}"
        if truth is not None:
            row += f" {tv[name]:13.6g} {_error(v, tv[name])}"
        print(row)
    for w in rec.warnings:
        print(f"warning: {w}")


def _error(value: float, truth: float) -> str:
    """The error column: relative, or the difference where the truth is zero (an
    undamped demo's damping)."""
    if truth == 0:
        return f"{value - truth:+9.3g}"
    return f"{100 * (value / truth - 1):+8.3f}%"


def _joint(args, settings) -> int:
    from platvib.apps.estimation import joint_estimate

    spec, q = load(args)
    je = joint_estimate(spec, args.joint, q, noise=args.noise, seed=args.seed, settings=settings)
    if args.plot:
        from platvib.plot import convergence

        convergence(
            je.result,
            je.fit,
            path=args.plot,
            title=f"{spec.name}: observer at {je.joint} vs the model's best 1-DOF fit",
            reference_label="model's 1-DOF fit",
        )
        info(args, f"wrote {args.plot}")
    if args.json:
        doc = je.result.to_dict()
        doc["joint"] = je.joint
        doc["problem"] = je.result.final.problem
        doc["band_hz"] = list(je.band_hz) if je.band_hz else None
        doc["model"] = {
            "fit": je.fit,
            "mode": je.mode,
            "locked": je.locked,
            "model_frequencies_hz": je.model_frequencies_hz,
        }
        doc["relative_error"] = je.errors()
        emit_json(doc)
    else:
        print(je.summary())
    return 0


def _joint_model(args) -> None:
    """``platvib estimate MODEL --joint J``: the positional is the model, as elsewhere."""
    from platvib.errors import ArgumentError

    if args.data and not args.demo and not args.data.lower().endswith(".csv"):
        if args.model != "paper" and args.model != args.data:
            raise ArgumentError(
                f"two models: {args.data!r} and --model {args.model!r}", field="--model"
            )
        args.model, args.data = args.data, None
    if args.data or args.demo:
        raise ArgumentError(
            "--joint simulates its own record: give --joint (with the model as MODEL or "
            "--model), DATA.csv or --demo, one of them",
            field="--joint",
        )
