"""``platvib map``: a heat map of one column of a grid sweep over two joints."""

from __future__ import annotations

from platvib.cli.common import add_alias, add_html_arg, add_json_arg, emit_json, info, write_html

__all__ = ["MAX_MAP_BYTES", "register", "run"]


def register(sub) -> None:
    p = sub.add_parser(
        "map", help="heat map of a grid sweep (e.g. f1_hz over theta2, theta3)", description=__doc__
    )
    p.add_argument("dir", metavar="DIR", help="a sweep directory (platvib sweep --out DIR)")
    p.add_argument("--x", required=True, metavar="JOINT", help="joint on the horizontal axis")
    p.add_argument("--y", required=True, metavar="JOINT", help="joint on the vertical axis")
    p.add_argument(
        "--value", default="f1_hz", metavar="COLUMN", help="column to map (default f1_hz)"
    )
    p.add_argument(
        "--agg",
        choices=("min", "max", "mean"),
        help="combine rows that share (x, y) when other joints vary too",
    )
    p.add_argument(
        "-o",
        "--out",
        dest="output",
        required=True,
        metavar="FILE.png|svg|pdf",
        help="figure to write (.png, .svg or .pdf)",
    )
    add_alias(p, "--output", "--out")
    add_json_arg(p)
    add_html_arg(p)
    p.set_defaults(func=run)


#: Largest table a map reads [bytes]: every column of the sweep (8 bytes a value, to verify
#: each part whole) and about MAP_ROW_OVERHEAD_BYTES a row of index and pivot copies.
MAX_MAP_BYTES = 2e9
MAP_ROW_OVERHEAD_BYTES = 100


def run(args) -> int:
    from platvib.apps.sweep import read_manifest, read_sweep
    from platvib.model.names import PAYLOAD_COLUMN
    from platvib.plot.maps import grid_table, heatmap

    manifest = read_manifest(args.dir)
    _check_axes(manifest, args)
    points = manifest.get("points", 0)
    need = points * (8 * max(len(manifest.get("columns", [])), 1) + MAP_ROW_OVERHEAD_BYTES)
    if need > MAX_MAP_BYTES:
        from platvib.errors import ArgumentError

        raise ArgumentError(
            f"a map of {points:.3g} configurations would hold about {need / 1e9:.2g} GB (every "
            f"column is read to verify each part; the cap is {MAX_MAP_BYTES / 1e9:g} GB): read "
            "the sweep in pieces with platvib.apps.sweep.read_sweep(dir, columns)",
            field="DIR",
        )
    table = read_sweep(args.dir)  # every column: a damaged part is refused, whichever column
    units = dict(manifest.get("joint_units", {}))
    units.setdefault(PAYLOAD_COLUMN, "kg")  # the payload axis of a grid sweep
    grid = grid_table(table, args.x, args.y, args.value, agg=args.agg)
    title = (
        f"{args.value} of model {manifest.get('model')} ({manifest['arguments'].get('variant')})"
    )
    heatmap(
        grid,
        args.x,
        args.y,
        args.value,
        x_unit=units.get(args.x, ""),
        y_unit=units.get(args.y, ""),
        path=args.output,
        title=title,
    )
    write_html(args, "map_report", grid, args.x, args.y, args.value, manifest=manifest, units=units)
    if args.json:
        emit_json(
            {
                "output": args.output,
                "x": args.x,
                "y": args.y,
                "value": args.value,
                "shape": list(grid.shape),
                "min": float(grid.min().min()),
                "max": float(grid.max().max()),
            }
        )
    else:
        info(args, f"wrote {args.output} ({grid.shape[1]} x {grid.shape[0]} cells)")
    return 0


def _check_axes(manifest: dict, args) -> None:
    """A map needs a grid sweep whose axes include --x and --y: say so before reading it."""
    from platvib.errors import ArgumentError

    arguments = manifest.get("arguments", {})
    kind = arguments.get("kind")
    axes = [a[0] for a in arguments.get("axes", []) if isinstance(a, list) and a]
    columns = manifest.get("columns", [])
    for name, what in ((args.x, "--x"), (args.y, "--y"), (args.value, "--value")):
        if columns and name not in columns:
            shown = ", ".join(c for c in columns if c != "point")
            raise ArgumentError(f"no column {name!r} (columns: {shown})", field=what)
    if kind is not None and kind != "grid":
        raise ArgumentError(
            f"{args.dir} is a {kind} sweep, not a grid sweep: a map needs "
            f"platvib sweep ... --grid {args.x}=LOW:HIGH:N,{args.y}=LOW:HIGH:N",
            field="DIR",
        )
    joints = manifest.get("joint_units", {})
    for name, what in ((args.x, "--x"), (args.y, "--y")):
        if name in joints and axes and name not in axes:
            raise ArgumentError(
                f"joint {name!r} was not swept (it keeps one value in every row); the swept "
                f"joints are {', '.join(axes)}: choose {what} among them",
                field=what,
            )
