"""``platvib isolate``: choose the isolator stiffness and damping.

Minimises the worst case over arm configurations of the peak tool transmissibility
``|ee_z / ground|`` over --fmin/--fmax (``--objective peak``) or of the RMS tool
displacement on a rough floor (``--objective rms``: ISO 8608 --iso-class at --speed,
or --psd FILE), over the isolator stiffness and damping ratio, with the static sag
``m g / k`` of the sprung weight at most --max-sag, the damping ratio within
[--zeta-min, --zeta-max] and the stiffness within [--k-min, --k-max]. With --tyre the
unsprung mass stands on that tyre (given, not searched). Prints a before/after table
and writes a Bode overlay and a trade-off plot to --out.

Rocking platforms (motion = "heave-pitch-roll"): --mounts scaled (default) scales every
mount together, keeping the model's stiffness ratios; --mounts symmetric gives every
mount one stiffness and one damping. --objective rms3d minimises the tool's 3-D RMS
displacement sqrt(rms_x^2 + rms_y^2 + rms_z^2) on the floor as a travelling profile over
the wheels at --speed (rear wheels delayed by wheelbase/speed; left and right tracks
with --track-coherence, default 0: uncorrelated). Stiffness, damping and the --k-min/
--k-max bounds are totals over the mounts; the sag is that of the sprung body, m g / sum k.
"""

from __future__ import annotations

from pathlib import Path

from platvib.cli.common import add_frequency_args, add_model_args, emit_json, info, load


def register(sub) -> None:
    p = sub.add_parser(
        "isolate",
        help="isolator design: stiffness and damping within a static-sag limit",
        description=__doc__,
    )
    add_model_args(p)
    g = p.add_argument_group("configurations (worst case over them)")
    g.add_argument("--configs", metavar="NAME,...", help="named configurations of the model")
    g.add_argument(
        "--samples", type=int, metavar="N", help="N random configurations within the joint ranges"
    )
    g.add_argument("--seed", type=int, default=0, help="seed of --samples (default 0)")
    o = p.add_argument_group("objective")
    o.add_argument(
        "--objective",
        choices=("peak", "rms", "rms3d"),
        default="peak",
        help="default: peak; rms3d: 3-D tool RMS on a travelling profile (rocking platforms)",
    )
    o.add_argument(
        "--track-coherence",
        type=float,
        default=0.0,
        metavar="G",
        help="left-right track correlation in [0, 1] of the travelling profile (default 0)",
    )
    add_frequency_args(o, points=200, log=None, what="frequencies of the peak search")
    o.add_argument("--linear", action="store_true", help="linear frequency grid (default: log)")
    o.add_argument("--iso-class", default="C", help="ISO 8608 floor class A-H (default C)")
    o.add_argument("--speed", type=float, default=1.0, help="travel speed [m/s] (default 1.0)")
    o.add_argument(
        "--psd",
        metavar="FILE.csv",
        help="floor PSD table instead of ISO 8608: columns frequency_hz,psd [m^2/Hz] or n,gd",
    )
    c = p.add_argument_group("constraints and isolator")
    c.add_argument(
        "--max-sag", type=float, default=0.02, help="largest static sag m g / k [m] (default 0.02)"
    )
    c.add_argument("--k-min", type=float, default=1e3, help="lowest stiffness [N/m] (default 1e3)")
    c.add_argument("--k-max", type=float, default=1e7, help="highest stiffness [N/m] (default 1e7)")
    c.add_argument("--zeta-min", type=float, default=0.05, help="lowest damping ratio (0.05)")
    c.add_argument("--zeta-max", type=float, default=1.0, help="highest damping ratio (1.0)")
    c.add_argument(
        "--isolator-mass",
        type=float,
        metavar="KG",
        help="unsprung mass [kg]: adds an isolator to a model without one",
    )
    c.add_argument(
        "--mounts",
        choices=("scaled", "symmetric"),
        default="scaled",
        help="rocking platforms: scale all mounts together (scaled, default) or one k and "
        "one c for every mount (symmetric)",
    )
    c.add_argument("--tyre", type=float, metavar="N/M", help="tyre stiffness [N/m] (quarter car)")
    c.add_argument("--tyre-damping", type=float, metavar="N*S/M", help="tyre damping [N s/m]")
    p.add_argument(
        "--out", default="platvib-out", metavar="DIR", help="directory of the PNGs (platvib-out/)"
    )
    p.add_argument("--no-plots", action="store_true", help="write no PNG")
    p.set_defaults(func=run)


def _configurations(args, spec, q_arm):
    from platvib.apps.isolation import sample_configurations
    from platvib.errors import ArgumentError, ConfigurationError

    single = bool(args.config or args.q)
    if args.configs and args.samples is not None:
        raise ArgumentError("give --configs or --samples, not both", field="--configs")
    if (args.configs or args.samples is not None) and single:
        raise ArgumentError("give --configs/--samples or --config/--q, not both", field="--configs")
    if args.configs:
        names = [n.strip() for n in args.configs.split(",") if n.strip()]
        if not names:
            raise ConfigurationError("no configuration names", field="--configs")
        return names
    if args.samples is not None:
        return sample_configurations(spec, args.samples, args.seed)
    return [(args.config or ("q" if args.q else "default"), tuple(q_arm))]


def _each(report, key: str, n: int):
    """A per-mount value of the 'current' column: the mean (the model's mounts may differ)."""
    value = getattr(report, key)
    return None if value is None else value / n


def _fmt(value, spec: str = ".4g") -> str:
    return "-" if value is None else format(value, spec)


def format_table(design) -> str:
    """The before/after table."""
    p = design.problem
    b, a = design.before, design.after
    rows = [
        ("stiffness [N/m]", b.stiffness, a.stiffness),
        ("damping [N s/m]", b.damping, a.damping),
        ("damping ratio", b.damping_ratio, a.damping_ratio),
        ("isolator frequency [Hz]", b.isolator_frequency_hz, a.isolator_frequency_hz),
        ("first arm frequency [Hz]", b.first_arm_frequency_hz, a.first_arm_frequency_hz),
        (f"peak |{p.output}/ground| [m/m]", b.peak_transmissibility, a.peak_transmissibility),
        ("  at [Hz]", b.peak_frequency_hz, a.peak_frequency_hz),
        (f"RMS {p.output} displacement [m]", b.rms_displacement_m, a.rms_displacement_m),
        (f"RMS {p.output} acceleration [m/s^2]", b.rms_acceleration_m_s2, a.rms_acceleration_m_s2),
        ("static sag m g/k [m]", b.static_sag_m, a.static_sag_m),
    ]
    if p.rocking:  # the paper's figures are those of the in-phase ground
        rows = [
            (label.replace(f"RMS {p.output}", f"RMS {p.output} in-phase"), b_, a_)
            for label, b_, a_ in rows
        ]
        rows[-1] = ("static sag m g/sum k [m]", b.static_sag_m, a.static_sag_m)
    if p.rocking and p.mount_mode == "symmetric":
        n = p.mount_count
        each = [
            ("per mount (mean) stiffness [N/m]", _each(b, "stiffness", n), a.stiffness / n),
            ("per mount (mean) damping [N s/m]", _each(b, "damping", n), a.damping / n),
        ]
        rows[2:2] = each
    if p.has_tool3d:
        rows += [
            ("RMS ee_x travelling [m]", b.rms_ee_x_m, a.rms_ee_x_m),
            ("RMS ee_y travelling [m]", b.rms_ee_y_m, a.rms_ee_y_m),
            ("RMS ee_z travelling [m]", b.rms_ee_z_m, a.rms_ee_z_m),
            ("3-D RMS tool travelling [m]", b.rms_3d_m, a.rms_3d_m),
        ]
    import numpy as np

    width = max([32] + [len(label) for label, _, _ in rows])
    f = p.frequency_hz
    grid = (
        "log" if f.size > 2 and np.allclose(np.diff(np.log(f)), np.log(f[1] / f[0])) else "linear"
    )
    lines = [
        f"isolator design for {p.spec.name}: objective {design.objective}, worst case over "
        f"{p.n_configurations} configuration(s), input {p.input_name}",
        f"peak over {f[0]:g}-{f[-1]:g} Hz ({f.size} {grid} points); floor {p.psd.label}, RMS over "
        f"{p.band_hz[0]:g}-{p.band_hz[1]:g} Hz ({p.rms_frequency_hz.size} log points, Simpson; "
        f"half-grid change {p.rms_convergence(a.stiffness, a.damping):.1e})",
        f"sprung mass {p.sprung_mass:.6g} kg; feasible k {design.stiffness_range[0]:.6g}-"
        f"{design.stiffness_range[1]:.6g} N/m; {design.evaluations} evaluations",
        f"{'':{width}} {b.label:>14} {a.label:>14}",
    ]
    if p.rocking:
        spread = (
            "one stiffness and one damping each"
            if p.mount_mode == "symmetric"
            else "all scaled together, the model's ratios kept"
        )
        lines.insert(3, f"mounts: {p.mount_count}, {spread}; totals below unless 'per mount'")
    if p.has_tool3d:
        lines.insert(
            4,
            f"travelling profile at {p.speed:g} m/s, track coherence {p.track_coherence:g}; "
            f"3-D RMS at the worst configuration "
            f"(half-grid change {p.tool3d_convergence(a.stiffness, a.damping):.1e})",
        )
    for label, before, after in rows:
        lines.append(f"{label:{width}} {_fmt(before):>14} {_fmt(after):>14}")
    lines.append(
        f"objective value {design.value:.6g} "
        f"(worst at configuration {design.worst_configuration!r})"
    )
    active = ", ".join(design.active_constraints) if design.active_constraints else "none"
    lines.append(f"active constraints: {active}")
    return "\n".join(lines)


def run(args) -> int:
    import numpy as np

    from platvib.analysis.excitation import ground_psd
    from platvib.analysis.frf import frequency_grid
    from platvib.apps.isolation import SearchBounds, design_isolator

    spec, q_arm = load(args)
    psd = ground_psd(args.iso_class, args.speed, csv_path=args.psd)
    bounds = SearchBounds(
        k_min=args.k_min,
        k_max=args.k_max,
        zeta_min=args.zeta_min,
        zeta_max=args.zeta_max,
        max_sag=args.max_sag,
    )
    freq = frequency_grid(args.fmin, args.fmax, args.points, not args.linear)
    configs = _configurations(args, spec, q_arm)
    design = design_isolator(
        spec,
        configs,
        objective=args.objective,
        frequency_hz=np.asarray(freq),
        psd=psd,
        band_hz=(args.fmin, args.fmax),
        bounds=bounds,
        isolator_mass=args.isolator_mass,
        tyre_stiffness=args.tyre,
        tyre_damping=args.tyre_damping,
        mounts=args.mounts,
        speed=args.speed,
        track_coherence=args.track_coherence,
    )
    files = []
    if not args.no_plots:
        from platvib.plot import isolation_bode, isolation_tradeoff

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        files = [out / "isolate_bode.png", out / "isolate_tradeoff.png"]
        isolation_bode(design, path=files[0])
        isolation_tradeoff(design, path=files[1])
    if args.json:
        doc = design.to_dict()
        doc["files"] = [str(f) for f in files]
        emit_json(doc)
    else:
        print(format_table(design))
    for f in files:
        info(args, f"wrote {f}")
    return 0
