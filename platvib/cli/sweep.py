"""``platvib sweep``: natural frequencies, damping, peak tool response over many configurations.

Writes a directory of Parquet part files and ``_manifest.json``;
``platvib.apps.sweep.read_sweep(DIR)`` reads them as one table, each part verified (not
``pandas.read_parquet``, which would also read a damaged, stray or foreign part).
``--resume`` continues a killed sweep; ``--workers N`` runs local processes,
``--scheduler ADDRESS`` a Dask distributed cluster.
"""

from __future__ import annotations

import os

from platvib.apps.sweep_columns import registered_columns
from platvib.cli.common import add_alias, add_frequency_args, add_model_args, emit_json, info, load

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="batch over configurations: grid or samples to Parquet (resumable, parallel)",
        description=__doc__,
    )
    add_model_args(p)
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--grid",
        metavar="SPEC",
        help="grid axes JOINT=LOW:HIGH:COUNT,... (e.g. theta2=-3.14:3.14:64,theta3=-2:2:64) "
        "or JOINT=COUNT for the joint's range; other joints stay at --config/--q; "
        "payload=LOW:HIGH:COUNT sweeps the payload mass [kg] (at the model's payload CoM, "
        "else a point mass at the tool)",
    )
    what.add_argument(
        "--samples", type=int, metavar="N", help="N configurations sampled within joint ranges"
    )
    p.add_argument(
        "--sobol", action="store_true", help="scrambled Sobol sampling (scipy.stats.qmc)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sampling (default 0)")
    p.add_argument(
        "--feasible",
        action="store_true",
        help="--samples: only poses the robot can take (links above the floor, out of the "
        "platform and of each other)",
    )
    p.add_argument(
        "--joints", metavar="J1,J2", help="joints to sample (default all; others stay at --q)"
    )
    p.add_argument(
        "--fields",
        metavar="F,..",
        help="columns to compute among "
        + ",".join(["f", "zeta", "mass", "peak", "sag", *(c.name for c in registered_columns())])
        + " (default f,zeta,mass,peak,sag)",
    )
    p.add_argument(
        "--move",
        metavar="AXIS:D:VMAX:AMAX",
        help="add the residual of a standard rest-to-rest platform move (e.g. x:1:0.5:1: axis "
        "x|y|yaw, distance [m or rad], vmax, amax): columns move_residual_m (unshaped), "
        "move_residual_shaped_m [m] and move_time_s (about 1-2 ms a configuration with a "
        "named shaper)",
    )
    p.add_argument(
        "--move-shaper",
        default="zvd",
        metavar="NAME",
        help="shaper of move_residual_shaped_m: none, zv, zvd, ei, ei2, opt or auto "
        "(default zvd; auto plans each configuration on its own: about 30x slower)",
    )
    add_frequency_args(p, log=None, what="peak search: frequencies")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--chunk", type=int, metavar="N", help="configurations per part file")
    p.add_argument("--resume", action="store_true", help="continue the sweep in DIR")
    p.add_argument("--workers", type=int, default=1, metavar="N", help="local worker processes")
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on a Dask distributed scheduler (tcp://...)"
    )
    p.add_argument(
        "--allow-large",
        dest="force",
        action="store_true",
        help="allow more than 10^9 configurations",
    )
    add_alias(p, "--force", "--allow-large")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary line")
    p.set_defaults(func=run)


def run(args) -> int:
    from platvib.apps.sweep import make_plan, run_sweep
    from platvib.apps.sweep_move import parse_move

    spec, q = load(args)
    move = None if args.move is None else parse_move(args.move, args.move_shaper)
    plan = make_plan(
        spec,
        model=args.model,
        grid=args.grid,
        samples=args.samples,
        sobol=args.sobol,
        seed=args.seed,
        joints=args.joints,
        q=q,
        fields=args.fields,
        fmin_hz=args.fmin,
        fmax_hz=args.fmax,
        points=args.points,
        chunk_size=args.chunk,
        force=args.force,
        feasible=args.feasible,
        move=move,
    )
    try:
        result = run_sweep(
            plan,
            args.out,
            resume=args.resume,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=False if (args.quiet or args.json) else None,
            quiet=args.quiet,
        )
    except KeyboardInterrupt:
        _interrupted(plan, args.out)
        return 130
    if args.json:
        doc = result.to_dict()
        doc["columns"] = plan.columns()
        emit_json(doc)
    elif not args.quiet:
        info(
            args,
            f"{result.points} configurations in {result.chunks} parts in {result.out} "
            f"({result.written} written now, {result.skipped} already there; "
            f"{result.rows} computed in {result.seconds:.2f} s)",
        )
    return 0


def _interrupted(plan, out) -> None:
    """On Ctrl-C: what is kept, and how to continue."""
    import sys

    from platvib.apps.sweep import done_chunks

    try:
        done = len(done_chunks(out)) if os.path.isdir(out) else 0
    except OSError:
        done = 0
    sys.stderr.write(
        f"platvib sweep: interrupted: {min(done, plan.n_chunks)} of {plan.n_chunks} parts are in "
        f"{out}; run the same command with --resume to continue it\n"
    )
