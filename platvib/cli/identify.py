"""``platvib identify``: fit joint (and isolator) stiffness, optionally damping, to measured modes
at several poses; say which parameters the data cannot determine; or choose the poses to
measure (``--design N``: D-optimal design)."""

from __future__ import annotations

import math

from platvib.cli.common import add_alias, add_json_arg, emit_json, info, warn
from platvib.errors import ArgumentError

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser(
        "identify",
        help="model updating: stiffness (and damping) from measured modes; pose design",
        description=__doc__,
    )
    p.add_argument(
        "files",
        nargs="*",
        metavar="[MODEL] DATA.csv",
        help="model (built-in name or file, default paper) and the long-form CSV of measured "
        "modes (columns: the joints, mode, frequency_hz, optional std_hz, damping_ratio, "
        "damping_ratio_std, shape_<dof>); with --design only [MODEL]",
    )
    p.add_argument(
        "--params",
        default="stiffness",
        metavar="KINDS",
        help="stiffness (default) or stiffness,damping",
    )
    p.add_argument(
        "--joints",
        metavar="J1,J2",
        help="joints (and 'isolator') whose parameters are fitted (default: all)",
    )
    p.add_argument(
        "--max-std",
        type=float,
        default=0.01,
        metavar="REL",
        help="a stiffness is identifiable when its relative std is at most this (default 0.01 "
        "= 1 %%)",
    )
    p.add_argument(
        "--max-damping-std",
        type=float,
        default=0.005,
        metavar="ZETA",
        help="a damping ratio is identifiable when its std is at most this absolute value or "
        "10 %% of the ratio (default 0.005)",
    )
    p.add_argument(
        "-o", "--out", dest="output", metavar="UPDATED.toml", help="write the updated model file"
    )
    add_alias(p, "--output", "--out")
    p.add_argument("--plot", metavar="FILE.png", help="draw the fit (or the design)")
    p.add_argument("--design", type=int, metavar="N", help="choose N poses to measure instead")
    p.add_argument(
        "--candidates",
        default="2000",
        metavar="M|SWEEP_DIR",
        help="candidate poses of --design: a number drawn inside the joint ranges (default "
        "2000), or a sweep directory (its joint columns)",
    )
    p.add_argument(
        "--modes", type=int, default=4, metavar="K", help="modes measured per pose (default 4)"
    )
    p.add_argument(
        "--noise",
        type=float,
        default=1e-3,
        metavar="REL",
        help="relative frequency std assumed by --design (default 0.001)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the candidate draw (default 0)")
    p.add_argument(
        "--rigid", action="store_true", help="drop the isolator (Table I model: rigid wheels)"
    )
    p.add_argument(
        "--no-gravity", action="store_true", help="drop the gravity stiffness (paper's model)"
    )
    add_json_arg(p)
    p.set_defaults(func=run)


def _spec(model: str, args):
    from platvib.model.spec import load_model

    spec = load_model(model)
    if args.rigid:
        spec = spec.rigid()
    if args.no_gravity:
        spec = spec.without_gravity()
    return spec


def _joints(args) -> list[str] | None:
    if not args.joints:
        return None
    names = [j.strip() for j in args.joints.split(",") if j.strip()]
    if not names:
        raise ArgumentError("expected joint names, comma separated", field="--joints")
    return names


def run(args) -> int:
    if args.design is not None:
        return _run_design(args)
    if len(args.files) not in (1, 2):
        raise ArgumentError("give [MODEL] DATA.csv (or --design N)", field="files")
    model, data_path = (["paper"] + args.files)[-2:]
    for flag, value in (("--max-std", args.max_std), ("--max-damping-std", args.max_damping_std)):
        if not (value > 0 and math.isfinite(value)):
            raise ArgumentError(f"must be a positive number, got {value}", field=flag)
    from platvib.apps.identify import fit, read_modal_csv, select_parameters
    from platvib.apps.identify.fit import Limits
    from platvib.apps.identify.report import fit_summary, format_fit, write_updated_model

    spec = _spec(model, args)
    kinds = [k.strip() for k in args.params.split(",") if k.strip()]
    params = select_parameters(spec, kinds, _joints(args))
    data = read_modal_csv(data_path, spec.joint_names, spec.free_dof_names())
    _sanity(args, spec, data.poses)
    limits = Limits(stiffness_rel=args.max_std, zeta_abs=args.max_damping_std)
    res = fit(spec, data, params, limits=limits)
    _sanity(args, res.updated_spec(), [])
    doc = fit_summary(res)
    if args.output:
        write_updated_model(res, args.output)
        doc["updated_model"] = args.output
        info(args, f"wrote {args.output}")
    if args.plot:
        from platvib.plot.identify import plot_fit

        plot_fit(res, path=args.plot)
        info(args, f"wrote {args.plot}")
    if args.json:
        emit_json(doc)
    else:
        print(format_fit(res))
    return 0


def _sanity(args, spec, poses) -> None:
    """Sanity warnings of a model and of the measured poses (joint ranges)."""
    from platvib.analysis.sanity import model_warnings

    for line in model_warnings(spec):
        warn(args, line)
    for q in poses:
        for line in model_warnings(spec, list(q)):
            warn(args, line)


def _run_design(args) -> int:
    if len(args.files) > 1:
        raise ArgumentError("--design takes only [MODEL] (no data file)", field="files")
    from platvib.apps.identify import design, select_parameters
    from platvib.apps.identify.report import design_summary, format_design

    spec = _spec(args.files[0] if args.files else "paper", args)
    _sanity(args, spec, [])
    params = select_parameters(spec, ("stiffness",), _joints(args))
    candidates = _candidates(args.candidates, spec)
    res = design(
        spec,
        args.design,
        candidates=candidates,
        n_modes=args.modes,
        params=params,
        rel_noise=args.noise,
        seed=args.seed,
    )
    if args.plot:
        from platvib.plot.identify import plot_design

        plot_design(res, path=args.plot)
        info(args, f"wrote {args.plot}")
    if args.json:
        emit_json(design_summary(res))
    else:
        print(format_design(res))
    return 0


def _candidates(text: str, spec):
    try:
        return int(text)
    except ValueError:
        pass
    try:  # a count written as a float (1e6, 2000.0)
        value = float(text)
    except ValueError:
        value = None
    if value is not None:
        if not (math.isfinite(value) and value == int(value) and value >= 1):
            raise ArgumentError(
                f"a positive whole number of candidates or a sweep directory, got {text!r}",
                field="--candidates",
            )
        return int(value)
    from platvib.apps.sweep import read_sweep

    table = read_sweep(text, columns=list(spec.joint_names))
    return table[list(spec.joint_names)].to_numpy(dtype=float)
