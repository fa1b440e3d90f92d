"""``platvib isolate``: choose the isolator stiffness and damping.

Minimises the worst case over arm configurations of the true peak tool transmissibility
``|ee_z / ground|`` over --fmin/--fmax (``--objective peak``; the grid's largest samples
refined with the model; a maximum at the band edge is flagged), of the RMS tool
displacement on a rough floor (``--objective rms``: ISO 8608 --iso-class at --speed,
or --psd FILE), of the RMS tool acceleration (``acc``) or of the ISO 2631-1
W_k-weighted RMS tool acceleration (``wk``), over the isolator stiffness and damping ratio,
with the static sag
``m g / k`` of the sprung weight at most --max-sag, the damping ratio within
[--zeta-min, --zeta-max] and the stiffness within [--k-min, --k-max]. With --tyre the
unsprung mass stands on that tyre (given, not searched). Prints a before/after table of
every metric (whatever the objective), the active bounds, and a warning naming every metric
the design makes worse by more than 20 %; writes a Bode overlay and a trade-off plot to --out.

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

from platvib.cli.common import (
    MAX_SAG_LIMIT_M,
    add_frequency_args,
    add_html_arg,
    add_model_args,
    emit_json,
    info,
    load,
    metres_at_most,
    warn,
    write_html,
)

__all__ = ["register", "run"]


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
        choices=("peak", "rms", "acc", "wk", "rms3d"),
        default="peak",
        help="peak (default): true peak |ee_z/ground| over the band; rms: RMS tool "
        "displacement; acc: RMS tool acceleration; wk: ISO 2631-1 W_k-weighted RMS tool "
        "acceleration; rms3d: 3-D tool RMS on a travelling profile (rocking platforms)",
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
    o.add_argument(
        "--floor",
        metavar="KIND:VALUE",
        help="a registered floor spectrum instead of --iso-class/--psd (iso8608:C, white:1e-6, "
        "csv:FILE, ...; platvib.analysis.spectra)",
    )
    c = p.add_argument_group("constraints and isolator")
    c.add_argument(
        "--max-sag",
        type=metres_at_most(MAX_SAG_LIMIT_M, "sag limit"),
        default=0.02,
        help=f"largest static sag m g / k [m] (default 0.02, at most {MAX_SAG_LIMIT_M:g})",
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
    p.add_argument(
        "--quiet", action="store_true", help="no progress lines on stderr (shown on a terminal)"
    )
    add_html_arg(p)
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


_STAGES = {
    "linearise": "configurations linearised",
    "search": "evaluations",
    "report": "reports",
    "tradeoff": "trade-off stiffnesses",
}


class _Progress:
    """Progress lines on stderr for a run longer than a couple of seconds: the stage and its
    count, at most one line every :attr:`every` seconds (none before :attr:`after`)."""

    after = 2.0
    every = 3.0

    def __init__(self, enabled: bool, stream=None):
        import sys
        import time

        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self._clock = time.perf_counter
        self.start = self._clock()
        self._last = self.start

    def __call__(self, stage: str, done: int, total) -> None:
        now = self._clock()
        if not self.enabled or now - self.start < self.after or now - self._last < self.every:
            return
        self._last = now
        count = f"{done}/{total}" if total else f"{done}"
        what = _STAGES.get(stage, stage)
        self.stream.write(f"isolate: {count} {what} ({now - self.start:.0f} s)\n")
        self.stream.flush()


def run(args) -> int:
    import sys

    import numpy as np

    from platvib.analysis.excitation import ground_psd
    from platvib.analysis.frf import frequency_grid
    from platvib.apps.isolation import SearchBounds, design_isolator, format_table

    spec, q_arm = load(args)
    if args.floor:
        from platvib.analysis.spectra import parse_floor

        psd = parse_floor(args.floor, args.speed)
    else:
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
        progress=_Progress(sys.stderr.isatty() and not (args.quiet or args.json)),
    )
    files = []
    if not args.no_plots:
        from platvib.plot import isolation_bode, isolation_tradeoff

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        files = [out / "isolate_bode.png", out / "isolate_tradeoff.png"]
        isolation_bode(design, path=files[0])
        isolation_tradeoff(design, path=files[1])
    for text in design.warnings:
        warn(args, text)
    write_html(args, "isolate_report", design, dict(design.to_dict(), files=list(map(str, files))))
    if args.json:
        doc = design.to_dict()
        doc["files"] = [str(f) for f in files]
        emit_json(doc)
    else:
        print(format_table(design, warnings=False))  # the warnings went to stderr
    for f in files:
        info(args, f"wrote {f}")
    return 0
