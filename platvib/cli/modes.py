"""``platvib modes``: natural frequencies, damped modes, shapes, participation, static sag."""

from __future__ import annotations

from platvib.cli.common import add_model_args, check_linear, emit_json, info, load


def register(sub) -> None:
    p = sub.add_parser(
        "modes",
        help="natural frequencies, damping ratios, mode shapes, static sag",
        description=__doc__,
    )
    add_model_args(p)
    p.add_argument("--plot", metavar="FILE.png", help="draw the first mode shapes on the arm")
    p.add_argument("--gif", metavar="FILE.gif", help="animate one mode (see --mode)")
    p.add_argument("--mode", type=int, default=1, help="mode of --gif, 1-based (default 1)")
    p.set_defaults(func=run)


def format_modes(result) -> str:
    """A readable table of the modes: undamped modes beside the damped ones."""
    lin = result.linear
    lines = [
        f"model {lin.spec.name} ({lin.variant}, gravity {'on' if lin.gravity else 'off'}), "
        f"input {lin.input_name}",
        "q = " + ", ".join(f"{k}={v:.4g}" for k, v in lin.q.items()),
        f"{'':>4} {'undamped modes':^31} | {'damped modes':^20}",
        f"{'mode':>4} {'f_n [Hz]':>11} {'m_eff':>8}  {'dominant':<8} | "
        f"{'f_d [Hz]':>11} {'zeta':>8}",
    ]
    from platvib.analysis.modes import dominant_dofs

    dom = dominant_dofs(result)
    fd = result.damped_frequencies_hz
    zeta = result.damping_ratios
    for i, fn in enumerate(result.natural_frequencies_hz):
        lines.append(
            f"{i + 1:>4} {fn:11.4f} {result.effective_mass_fraction[i]:8.5f}  "
            f"{lin.free_names[dom[i]]:<8} | {fd[i]:11.4f} {zeta[i]:8.4f}"
        )
    sag = result.static_sag()
    lines.append(
        "static tool sag [mm]: " + ", ".join(f"{a}={1e3 * v:+.3f}" for a, v in zip("xyz", sag))
    )
    lines.append(
        "(m_eff: effective-mass fraction for vertical ground motion; damped modes ascending, "
        "an overdamped one has f_d = 0)"
    )
    return "\n".join(lines)


def run(args) -> int:
    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes

    spec, q = load(args)
    lin = linearize(spec, q)
    check_linear(args, lin)
    result = modes(lin)
    if args.plot:
        from platvib.plot import mode_shapes

        mode_shapes(
            result, path=args.plot, title=f"{spec.name} ({result.linear.variant}): mode shapes"
        )
        info(args, f"wrote {args.plot}")
    if args.gif:
        from platvib.errors import ArgumentError
        from platvib.plot import animate_mode

        if not 1 <= args.mode <= result.linear.n:
            raise ArgumentError(f"needs 1 to {result.linear.n}, got {args.mode}", field="--mode")
        if not args.gif.lower().endswith(".gif"):
            raise ArgumentError("an animation file must end in .gif", file=args.gif)
        animate_mode(result, args.mode - 1, path=args.gif)
        info(args, f"wrote {args.gif}")
    if args.json:
        emit_json(result.summary())
    else:
        print(format_modes(result))
    return 0
