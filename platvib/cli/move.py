"""``platvib move``: drive the platform rest to rest; the tool's residual vibration, shaped.

The platform moves along one axis (surge x, sway y or yaw) from rest to rest within
``--vmax`` and ``--amax`` (and ``--jerk``), or along a given acceleration profile
(``--profile CSV``). The input shaper is designed on the modes at the pose that reach the
tool; the residual is the peak deviation of the tool from its rest position relative to the
platform after the commanded profile ends, and the settle time the time after that until the
tool stays within ``--tolerance``.
"""

from __future__ import annotations

import numpy as np

from platvib.cli.common import (
    add_html_arg,
    add_model_args,
    check_linear,
    emit_json,
    info,
    load,
    warn,
)

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser(
        "move",
        help="a platform move: the tool's residual vibration, input shaping",
        description=__doc__,
    )
    add_model_args(p)
    p.add_argument("--axis", default="x", choices=("x", "y", "yaw"), help="driven axis (default x)")
    p.add_argument("--distance", type=float, help="distance [m, or rad for yaw]")
    p.add_argument("--vmax", type=float, help="speed limit [m/s or rad/s]")
    p.add_argument("--amax", type=float, help="acceleration limit [m/s^2 or rad/s^2]")
    p.add_argument("--jerk", type=float, help="jerk limit [m/s^3] (default: steps of acceleration)")
    p.add_argument(
        "--profile",
        metavar="CSV",
        help="drive this acceleration profile instead (columns time_s, acceleration_m_s2; "
        "rest to rest, samples at most 10 ms apart)",
    )
    p.add_argument(
        "--shaper",
        default="auto",
        choices=("none", "zv", "zvd", "ei", "ei2", "opt", "auto"),
        help="input shaper (default auto: the shortest that meets --robustness)",
    )
    p.add_argument(
        "--robustness",
        type=float,
        default=0.2,
        help="relative error of every natural frequency the shaper must tolerate (default 0.2)",
    )
    p.add_argument(
        "--tolerance",
        type=float,
        default=1e-4,
        help="settle tolerance and residual the tool may keep [m] (default 1e-4)",
    )
    p.add_argument(
        "--bump",
        metavar="H,L",
        help="instead of a drive: a half-sine bump of height H and length L [m] under every "
        "wheel in turn at --speed (the wheelbase delay on a rocking platform)",
    )
    p.add_argument(
        "--road", metavar="CSV", help="instead of a drive: a road profile (distance_m, height_m)"
    )
    p.add_argument("--speed", type=float, help="travel speed over --bump or --road [m/s]")
    p.add_argument(
        "--samples", type=int, help="also plan the move at N random poses: the table and the worst"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of --samples (default 0)")
    p.add_argument("--simulate", action="store_true", help="check in the nonlinear simulator")
    p.add_argument("--move-to", metavar="CONFIG", help="the arm moves to CONFIG during the drive")
    p.add_argument("--plot", metavar="FILE.png|svg|pdf", help="time histories, shaped and unshaped")
    add_html_arg(p)
    p.set_defaults(func=run)


def _check(args) -> None:
    from platvib.errors import ArgumentError

    if args.move_to:
        if args.bump or args.road or args.profile or args.samples:
            raise ArgumentError(
                "--move-to takes a drive (--distance, --vmax, --amax), not --bump, --road, "
                "--profile or --samples",
                field="--move-to",
            )
        if args.shaper == "none":
            raise ArgumentError("--move-to schedules a shaper: give one", field="--shaper")
    if args.simulate and (args.bump or args.road):
        raise ArgumentError("--simulate checks a drive, not --bump/--road", field="--simulate")
    if args.bump or args.road:
        if args.bump and args.road:
            raise ArgumentError("give --bump or --road, not both", field="--bump")
        if args.speed is None:
            raise ArgumentError("--bump and --road need --speed V [m/s]", field="--speed")
        if any(getattr(args, f) is not None for f in ("distance", "vmax", "amax", "profile")):
            raise ArgumentError(
                "--bump/--road take no drive (--distance, --profile)", field="--bump"
            )
        return
    if args.speed is not None:
        raise ArgumentError("--speed applies to --bump or --road", field="--speed")
    if args.profile is None:
        for flag in ("distance", "vmax", "amax"):
            if getattr(args, flag) is None:
                raise ArgumentError(
                    f"--{flag} is required (or give --profile CSV)", field=f"--{flag}"
                )
    elif any(getattr(args, f) is not None for f in ("distance", "jerk")):
        raise ArgumentError("give --profile or --distance/--jerk, not both", field="--profile")
    if args.samples is not None and args.samples < 1:
        raise ArgumentError(f"must be at least 1, got {args.samples}", field="--samples")


def run(args) -> int:
    from platvib.analysis.linear import linearize
    from platvib.apps.move import plan_move
    from platvib.apps.move.profiles import from_csv

    _check(args)
    if args.bump or args.road:
        return _run_ground(args)
    spec, q = load(args)
    profile = from_csv(args.profile) if args.profile else None
    if (
        profile is not None
        and args.vmax is not None
        and profile.peak_velocity() > args.vmax * (1 + 1e-9)
    ):
        warn(
            args,
            f"the profile's peak speed {profile.peak_velocity():.4g} exceeds --vmax {args.vmax:g}",
        )
    lin = linearize(spec, q)
    check_linear(args, lin)
    options = dict(
        distance=args.distance,
        vmax=args.vmax,
        amax=args.amax,
        jerk=args.jerk,
        profile=profile,
        shaper=args.shaper,
        robustness=args.robustness,
        tolerance=args.tolerance,
    )
    result = plan_move(lin, args.axis, **options)
    for line in result.warnings:
        warn(args, line)
    doc = dict(model=spec.name, variant=lin.variant, q=dict(lin.q), **result.summary())
    if args.simulate and not args.move_to:
        doc["nonlinear"] = _simulate(lin, args.axis, result)
    if args.move_to:
        _move_to(args, spec, lin, result, doc)
    if args.samples:
        doc["samples"] = _samples(args, spec, options)
        unstable = sum(row["statically_unstable"] for row in doc["samples"]["table"])
        if unstable:
            doc.setdefault("warnings", []).append(
                f"{unstable} of {args.samples} sampled poses are statically unstable (K not "
                "positive definite: a mode that does not decay has no residual)"
            )
    if args.plot or args.html:
        histories = _histories(result)
    if args.plot:
        from platvib.plot.move import move_history

        move_history(
            histories,
            path=args.plot,
            title=f"{spec.name}: {args.axis} move, the tool relative to the platform",
            tolerance_m=args.tolerance,
        )
        info(args, f"wrote {args.plot}")
    if args.html:
        from platvib.cli.common import write_html

        figure = _plotly(histories)
        short = {k: v for k, v in doc.items() if k != "profile"}
        write_html(args, "simple_report", "platform move", short, figures=[figure], model=spec, q=q)
    if args.json:
        emit_json(doc)
    else:
        _print(doc, result)
    return 0


def _simulate(lin, axis: str, result) -> dict:
    """The commanded move in the nonlinear simulator: its residual (sampled every 1 ms over
    the settle time and 0.5 s more) and its largest difference from the linear response."""
    import numpy as np

    from platvib.apps.simulate.drive import simulate_drive

    end = result.profile.duration
    t = np.arange(0.0, end + result.settle_time_s + 0.5, 1e-3)
    sim = simulate_drive(lin, axis, result.profile, t)
    linear = result.system.history(result.profile, t)
    after = t > end
    peak = np.abs(sim.tool_deviation[:, after]).max(axis=1)
    diff = np.abs(sim.tool_deviation - linear).max(axis=1)
    return {
        "residual": {k: float(v) for k, v in zip(("ee_x_m", "ee_y_m", "ee_z_m"), peak)},
        "max_difference_from_linear_m": float(diff.max()),
        "relative_difference": float(diff.max() / max(np.abs(linear).max(), 1e-300)),
        "sample_step_s": 1e-3,
    }


def _target(args, spec) -> tuple[float, ...]:
    """``--move-to``: a configuration name or comma-separated joint values."""
    from platvib.errors import ArgumentError, PlatvibError

    text = args.move_to.strip()
    try:
        if text in spec.configurations:
            return spec.configuration(text)
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            names = ", ".join(spec.configurations) or "none"
            raise ArgumentError(
                f"{text!r} is neither a configuration (the model has: {names}) nor joint values",
                field="--move-to",
            ) from None
        return spec.configuration(q=values)
    except ArgumentError:
        raise
    except PlatvibError as exc:
        raise ArgumentError(str(exc), field="--move-to") from None


def _move_to(args, spec, lin, result, doc: dict) -> None:
    """The arm moving to ``--move-to`` during the drive: the scheduled shaper, the fixed one
    (tuned at the start pose) and the unshaped move in the nonlinear simulator. The binding
    keys then describe the commanded (scheduled) move as simulated, ``unshaped`` and
    ``residual_ratio`` the nonlinear unshaped move; ``shaper``, ``robustness`` and
    ``jerk_limited`` stay the start pose's linear design (the scheduled shapers are under
    ``scheduled``)."""
    from platvib.apps.move.profiles import sampled
    from platvib.apps.move.schedule import compare_drives

    name = result.shaper.name if result.shaper is not None else args.shaper
    if name == "auto":  # auto found nothing to shape
        name = "zvd"
    q_start = [lin.q[j] for j in spec.joint_names]
    out = compare_drives(
        spec, q_start, _target(args, spec), args.axis, result.unshaped, name,
        tail_s=max(1.0, 0.5 * result.unshaped.duration), tolerance=args.tolerance,
    )  # fmt: skip
    keys = ("ee_x_m", "ee_y_m", "ee_z_m")

    def xyz(v):
        return {k: float(x) for k, x in zip(keys, v)}

    def ratio(drive: dict, key: str = "residual") -> float | None:
        """``drive``'s peak over the unshaped drive's; key ``drive_residual``: the vibration
        the platform's motion causes (the arm moving alone subtracted), the part a platform
        shaper acts on (docs/conventions.md, "Platform motion")."""
        top = float(out["unshaped"][key].max())
        return float(drive[key].max()) / top if top > 0 else None

    sched = out["scheduled"]
    fine = sampled(sched["profile"], 1e-3)
    doc["profile"] = {
        "time_s": fine.time_s.tolist(),
        "acceleration_m_s2": fine.acceleration.tolist(),
    }
    doc["move_time_s"] = sched["move_time_s"]
    doc["residual"] = xyz(sched["residual"])
    doc["settle_time_s"] = sched["settle_time_s"]
    doc["residual_ratio"] = ratio(sched)
    doc["unshaped"] = {
        "residual": xyz(out["unshaped"]["residual"]),
        "settle_time_s": out["unshaped"]["settle_time_s"],
    }
    doc["scheduled"] = {
        "shaper": name,
        "residual": xyz(sched["residual"]),
        "residual_ratio": ratio(sched),
        "settle_time_s": sched["settle_time_s"],
        "move_time_s": sched["move_time_s"],
        "q_end": list(_target(args, spec)),
        "edges": [
            {"design_time_s": t, "times_s": s.times_s.tolist(),
             "amplitudes": s.amplitudes.tolist(), "modes_hz": list(s.modes_hz)}
            for t, s in zip(sched["edge_times_s"], sched["shapers"])
        ],
        "residual_definition": "peak |tool - tool of the reference path| in the platform "
        "frame after the drive and the arm's motion end (nonlinear simulator)",
        "drive_residual": xyz(sched["drive_residual"]),
        "drive_residual_ratio": ratio(sched, "drive_residual"),
        "drive_residual_definition": "the same peak of the deviation minus the deviation of "
        "the arm moving alone on a platform at rest (the vibration the drive causes)",
    }  # fmt: skip
    fixed = out["fixed"]
    doc["fixed_shaper_residual"] = xyz(fixed["residual"])
    doc["fixed_shaper_residual_ratio"] = ratio(fixed)
    doc["fixed_shaper_move_time_s"] = fixed["move_time_s"]
    doc["fixed_shaper_drive_residual"] = xyz(fixed["drive_residual"])
    doc["fixed_shaper_drive_residual_ratio"] = ratio(fixed, "drive_residual")
    doc["unshaped_drive_residual"] = xyz(out["unshaped"]["drive_residual"])
    doc["unshaped_nonlinear_residual"] = xyz(out["unshaped"]["residual"])
    doc["arm_only_residual"] = xyz(out["arm_only"]["residual"])
    doc["warnings"] = list(doc.get("warnings", [])) + out["warnings"]
    if sched["settle_time_s"] is None:
        doc["warnings"].append("the scheduled move has not settled at the end of the simulation")


def _histories(result) -> dict:
    """``label -> (t, acceleration, deviation, move_time)`` of the shaped and unshaped moves."""
    import numpy as np

    out = {}
    horizon = max(
        result.profile.duration + result.settle_time_s,
        result.unshaped.duration + result.unshaped_settle_time_s,
    )
    horizon += 0.3 * result.profile.duration
    t = np.arange(0.0, horizon, 1e-3)
    for label, prof in (
        (f"shaped ({result.shaper.name})" if result.shaper else "commanded", result.profile),
        ("unshaped", result.unshaped),
    ):
        if label == "unshaped" and result.shaper is None:
            continue
        out[label] = (t, prof.at(t), result.system.history(prof, t), prof.duration)
    return out


def _plotly(histories: dict):
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=4, cols=1, shared_xaxes=True, vertical_spacing=0.04)
    for i, (label, (t, acc, dev, _)) in enumerate(histories.items()):
        color = f"hsl({(i * 140) % 360}, 60%, 40%)"
        fig.add_trace(
            go.Scatter(x=t, y=acc, name=f"{label}: acceleration", line=dict(color=color)), 1, 1
        )
        for k, name in enumerate(("ee_x", "ee_y", "ee_z")):
            fig.add_trace(
                go.Scatter(
                    x=t, y=dev[k] * 1e3, name=f"{label}: {name} [mm]", line=dict(color=color)
                ),
                k + 2,
                1,
            )
    fig.update_xaxes(title_text="time [s]", row=4, col=1)
    fig.update_layout(height=800, title="platform acceleration [m/s^2] and tool deviation [mm]")
    return fig


def _samples(args, spec, options) -> dict:
    """The move at ``--samples`` random poses (joint ranges, seeded): table and worst."""
    import numpy as np

    from platvib.analysis.linear import linearize
    from platvib.apps.move import plan_move
    from platvib.errors import UnstableError

    rng = np.random.default_rng(args.seed)
    lo = np.array([spec.joint_range(n)[0] for n in spec.joint_names])
    hi = np.array([spec.joint_range(n)[1] for n in spec.joint_names])
    rows = []
    for _ in range(args.samples):
        q = rng.uniform(lo, hi)
        lin = linearize(spec, q)
        try:
            r = plan_move(lin, args.axis, **options, compare_jerk_limited=False)
        except UnstableError:  # statically unstable: no mode decays, no residual
            rows.append({"q": q.tolist(), "statically_unstable": True, **dict.fromkeys(_ROW)})
            continue
        rows.append(
            {
                "q": q.tolist(),
                "statically_unstable": False,
                "shaper": r.shaper.name if r.shaper else "none",
                "move_time_s": r.move_time_s,
                "residual_m": float(np.max(r.residual)),
                "unshaped_residual_m": float(np.max(r.unshaped_residual)),
                "residual_ratio": r.summary()["residual_ratio"],
                "robust_worst_ratio": max(r.robustness["ratios"]),
                "meets": r.robustness["meets"],
                "settle_time_s": r.settle_time_s,
            }
        )
    stable = [i for i, row in enumerate(rows) if row["residual_m"] is not None]
    worst = max(stable, key=lambda i: rows[i]["residual_m"]) if stable else None
    return {"seed": args.seed, "table": rows, "worst": worst}


#: The per-pose figures of ``--samples`` (None on a statically unstable pose).
_ROW = (
    "shaper", "move_time_s", "residual_m", "unshaped_residual_m", "residual_ratio",
    "robust_worst_ratio", "meets", "settle_time_s",
)  # fmt: skip


def _mm(residual: dict) -> str:
    """A residual's ``ee_x/y/z`` [m] as ``x / y / z`` in mm, as the tables print it."""
    return " / ".join(f"{residual[k] * 1e3:.4g}" for k in ("ee_x_m", "ee_y_m", "ee_z_m"))


def _print(doc: dict, result) -> None:
    mm = 1e3
    print(f"model {doc['model']} ({doc['variant']}), axis {doc['axis']}")
    if result.modes:
        shaped = ", ".join(
            f"{m.frequency_hz:.3f} Hz (zeta {m.zeta:.3f}, weight {m.weight:.2f})"
            for m in result.modes
        )
        print(f"modes shaped: {shaped}")
    sh = doc["shaper"]
    if result.shaper is not None:
        print(
            f"shaper {sh['name']}: {len(sh['times_s'])} impulses "
            f"over {result.shaper.duration:.4f} s"
        )
    else:
        print("shaper: none")
    if "scheduled" in doc:
        _print_scheduled(doc)
        return
    added = doc["move_time_s"] - doc["unshaped_move_time_s"]
    line = (
        f"move time {doc['move_time_s']:.4f} s "
        f"(unshaped {doc['unshaped_move_time_s']:.4f} s, +{added:.4f} s"
    )
    if result.modes:
        low = min(m.frequency_hz for m in result.modes)
        line += f" = {added * low:.2f} periods of {low:.3f} Hz"
    print(line + ")")
    r, u = doc["residual"], doc["unshaped"]["residual"]
    print("residual ee_x/y/z [mm]: " + _mm(r) + "   unshaped: " + _mm(u))
    if doc["residual_ratio"] is not None:
        print(f"residual ratio {doc['residual_ratio']:.2%}")
    rob = doc["robustness"]
    print(
        f"every frequency x {rob['factors'][0]:.2f}..{rob['factors'][-1]:.2f}: worst ratio "
        f"{max(rob['ratios']):.2%} ({'meets' if rob['meets'] else 'misses'} the limit)"
    )
    tol = doc["tolerance_m"] * mm
    print(
        f"settle to {tol:g} mm: {doc['settle_time_s']:.4f} s after the move "
        f"(unshaped {doc['unshaped']['settle_time_s']:.4f} s)"
    )
    nl = doc.get("nonlinear")
    if nl:
        res = _mm(nl["residual"])
        print(
            f"nonlinear simulator: residual [mm] {res}; largest difference from the linear "
            f"response {nl['relative_difference']:.2%} of its peak"
        )
    jl = doc.get("jerk_limited")
    if jl:
        res = _mm(jl["residual"])
        print(
            f"jerk-limited (ruckig, jerk {jl['jerk_m_s3']:.4g}) "
            f"in the same {jl['move_time_s']:.4f} s: "
            f"residual [mm] {res}, settles in {jl['settle_time_s']:.4f} s"
        )
    if "samples" in doc:
        s = doc["samples"]
        print(
            f"{'pose':>4} {'shaper':>6} {'T [s]':>8} {'res [mm]':>10} "
            f"{'unsh [mm]':>10} {'robust':>8}"
        )
        for i, row in enumerate(s["table"]):
            if row["residual_m"] is None:
                print(f"{i:4d} statically unstable (K not positive definite): no residual")
                continue
            print(
                f"{i:4d} {row['shaper']:>6} {row['move_time_s']:8.4f} "
                f"{row['residual_m'] * mm:10.4g} "
                f"{row['unshaped_residual_m'] * mm:10.4g} {row['robust_worst_ratio']:8.2%}"
            )
        print(f"worst: pose {s['worst']}" if s["worst"] is not None else "worst: none stable")


def _print_scheduled(doc: dict) -> None:
    """The arm moving during the drive: the three drives in the nonlinear simulator."""
    mm = 1e3
    sc = doc["scheduled"]
    print(
        f"arm moving to {', '.join(f'{v:.4g}' for v in sc['q_end'])} during the drive "
        "(nonlinear simulator; residual: the tool's deviation from its rest path after the "
        "move, ee_x/y/z [mm])"
    )
    rows = (
        (f"scheduled {sc['shaper']}", sc["residual"], sc["move_time_s"], sc["residual_ratio"],
         sc["drive_residual"], sc["drive_residual_ratio"]),
        ("fixed (start pose)", doc["fixed_shaper_residual"], doc["fixed_shaper_move_time_s"],
         doc["fixed_shaper_residual_ratio"], doc["fixed_shaper_drive_residual"],
         doc["fixed_shaper_drive_residual_ratio"]),
        ("unshaped", doc["unshaped_nonlinear_residual"], doc["unshaped_move_time_s"], 1.0,
         doc["unshaped_drive_residual"], 1.0),
        ("arm alone", doc["arm_only_residual"], None, None, None, None),
    )  # fmt: skip
    for label, res, move_t, ratio, drive, drive_r in rows:
        line = f"  {label:>20}: " + _mm(res)
        if move_t is not None:
            line += f"   move {move_t:.4f} s"
        if ratio is not None:
            line += f"   {ratio:.2%} of unshaped"
        if drive is not None:
            line += "; drive's part " + _mm(drive)
            if drive_r is not None:
                line += f" ({drive_r:.2%})"
        print(line)
    print(
        "  (drive's part: the deviation minus the arm moving alone's, the vibration the "
        "platform's motion causes, the part a platform shaper acts on)"
    )
    st = sc["settle_time_s"]
    tol = doc["tolerance_m"] * mm
    print(
        f"settle to {tol:g} mm: "
        + (f"{st:.4f} s after the move" if st is not None else "not within the simulation")
    )


def _run_ground(args) -> int:
    """``--bump`` or ``--road``: the tool (absolute, ground frame) while driving over it."""
    from platvib.analysis.linear import linearize
    from platvib.apps.move.ground import bump_profile, ground_response, road_from_csv
    from platvib.cli.common import parse_floats
    from platvib.errors import ArgumentError

    spec, q = load(args)
    if args.bump:
        values = parse_floats(args.bump, "--bump")
        if len(values) != 2:
            raise ArgumentError("give --bump HEIGHT,LENGTH [m]", field="--bump")
        dist, height = bump_profile(*values)
    else:
        dist, height = road_from_csv(args.road)
    lin = linearize(spec, q)
    check_linear(args, lin)
    res = ground_response(lin, dist, height, args.speed, tolerance=args.tolerance)
    doc = dict(
        model=spec.name,
        variant=lin.variant,
        q=dict(lin.q),
        input="bump" if args.bump else "road",
        speed_m_s=args.speed,
        tolerance_m=args.tolerance,
        **res.summary(),
    )
    if args.plot:
        from platvib.plot.move import move_history

        t = res.time_s
        wheel = np.interp(t * args.speed, dist, height, left=0.0, right=0.0)
        move_history(
            {"ground": (t, wheel, res.values, res.input_end_s)},
            path=args.plot,
            title=f"{spec.name}: {doc['input']} at {args.speed:g} m/s (front wheel's height)",
            tolerance_m=args.tolerance,
            input_label="front wheel [m]",
        )
        info(args, f"wrote {args.plot}")
    if args.html:  # the summary (its time histories are in --json)
        from platvib.cli.common import write_html

        short = {k: v for k, v in doc.items() if not isinstance(v, list) or len(v) < 50}
        title = f"ground input ({doc['input']})"
        write_html(args, "simple_report", title, short, model=spec, q=q)
    if args.json:
        emit_json(doc)
        return 0
    mm = 1e3
    print(f"model {spec.name} ({lin.variant}), {doc['input']} at {args.speed:g} m/s")
    for i, name in enumerate(res.outputs):
        print(
            f"{name}: peak {res.peak[i] * mm:.4g} mm, RMS {res.rms[i] * mm:.4g} mm, residual after "
            f"the last wheel {res.residual[i] * mm:.4g} mm"
        )
    print(
        f"the last wheel leaves the profile at {res.input_end_s:.4f} s; settles to "
        f"{args.tolerance * mm:g} mm {res.settle_time_s:.4f} s later"
    )
    return 0
