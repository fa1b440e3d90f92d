"""``platvib modes``: natural frequencies, damped modes, shapes, participation, static sag."""

from __future__ import annotations

import math

from platvib.cli.common import (
    add_html_arg,
    add_model_args,
    check_linear,
    emit_json,
    info,
    load,
    write_html,
)

__all__ = ["format_modes", "register", "run"]


def register(sub) -> None:
    p = sub.add_parser(
        "modes",
        help="natural frequencies, damping ratios, mode shapes, static sag",
        description=__doc__,
    )
    add_model_args(p)
    p.add_argument(
        "--plot", metavar="FILE.png|svg|pdf", help="draw mode shapes on the bodies (see --modes)"
    )
    p.add_argument(
        "--modes",
        metavar="N1,N2,...",
        help="modes of --plot, 1-based, comma separated (default 1,2,3,4)",
    )
    p.add_argument("--gif", metavar="FILE.gif", help="animate one mode (see --mode)")
    p.add_argument("--mode", type=int, default=1, help="mode of --gif, 1-based (default 1)")
    add_html_arg(p)
    p.set_defaults(func=run)


def format_modes(result) -> str:
    """A readable table of the modes: undamped modes beside the damped ones."""
    lin = result.linear
    lines = [
        f"model {lin.spec.name} ({lin.variant}, gravity {'on' if lin.gravity else 'off'}), "
        f"input {lin.input_name}",
        "q = " + ", ".join(f"{k}={v:.4g}" for k, v in lin.q.items()),
        f"{'':>4} {'undamped modes':^31} | {'damped modes':^20}",
        f"{'mode':>4} {'f_n [Hz]':>11} {'m_eff [-]':>9} {'dominant':<8} | "
        f"{'f_d [Hz]':>11} {'zeta [-]':>8}",
    ]
    from platvib.analysis.modes import dominant_dofs

    dom = dominant_dofs(result)
    fd = result.damped_frequencies_hz
    zeta = result.damping_ratios
    for i, fn in enumerate(result.natural_frequencies_hz):
        lines.append(
            f"{i + 1:>4} {fn:11.4f} {result.effective_mass_fraction[i]:9.5f} "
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


def _mode_list(text: str | None, n: int) -> list[int] | None:
    """0-based mode indices from ``--modes 1,5,7`` (None: the figure's default)."""
    from platvib.errors import ArgumentError

    if not text:
        return None
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ArgumentError(
            f"expected comma-separated mode numbers, got {text!r}", field="--modes"
        ) from None
    bad = [v for v in values if not 1 <= v <= n]
    if bad or not values:
        raise ArgumentError(f"modes are 1 to {n}, got {text!r}", field="--modes")
    return [v - 1 for v in values]


def run(args) -> int:
    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes

    spec, q = load(args)
    lin = linearize(spec, q)
    check_linear(args, lin)
    result = modes(lin)
    n = result.linear.n
    residual = result.residual()
    if not math.isfinite(residual):  # never an unchecked answer printed as a success
        from platvib.errors import IllConditionedError

        raise IllConditionedError(
            f"the modes do not check (residual {residual}): the model's numbers leave double "
            "precision (a mass or inertia in the wrong units?)",
            file=spec.source,
        )
    if args.plot:
        from platvib.plot import mode_shapes

        mode_shapes(
            result,
            _mode_list(args.modes, result.linear.n),
            path=args.plot,
            title=f"{spec.name} ({result.linear.variant}): mode shapes",
        )
        info(args, f"wrote {args.plot}")
    if args.gif:
        from platvib.errors import ArgumentError
        from platvib.plot import animate_mode
        from platvib.plot.modeshapes import stderr_progress

        if not 1 <= args.mode <= result.linear.n:
            raise ArgumentError(f"needs 1 to {result.linear.n}, got {args.mode}", field="--mode")
        if not args.gif.lower().endswith(".gif"):
            raise ArgumentError("an animation file must end in .gif", file=args.gif)
        animate_mode(result, args.mode - 1, path=args.gif, progress=stderr_progress("modes --gif"))
        info(args, f"wrote {args.gif}")
    indices = _mode_list(args.modes, n)
    write_html(args, "modes_report", spec, q, result.summary(), result, indices=indices)
    if args.json:
        emit_json(result.summary())
    else:
        print(format_modes(result))
    return 0
