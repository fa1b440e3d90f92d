"""``platvib frf``: frequency response from the input displacement to an output."""

from __future__ import annotations

from platvib.commands._common import add_model_args, emit_json, info, load


def register(sub) -> None:
    p = sub.add_parser(
        "frf", help="frequency response from the ground input to an output", description=__doc__
    )
    add_model_args(p)
    p.add_argument(
        "--output", default="ee_z", help="a DOF name or ee_x, ee_y, ee_z (default: ee_z)"
    )
    p.add_argument("--fmin", type=float, default=1.0, help="lowest frequency [Hz] (default 1)")
    p.add_argument("--fmax", type=float, default=100.0, help="highest frequency [Hz] (default 100)")
    p.add_argument("--points", type=int, default=100, help="number of frequencies (default 100)")
    p.add_argument("--log", action="store_true", help="logarithmic frequency grid")
    p.add_argument("--csv", metavar="FILE", help="write the response as CSV")
    p.add_argument("--plot", metavar="FILE.png", help="write a Bode diagram")
    p.set_defaults(func=run)


def run(args) -> int:
    from platvib.frf import frequency_grid, frf
    from platvib.linear import linearize

    spec, q = load(args)
    freq = frequency_grid(args.fmin, args.fmax, args.points, args.log)
    lin = linearize(spec, q)
    resp = frf(lin, args.output, freq)
    if args.csv:
        resp.write_csv(args.csv)
        info(args, f"wrote {args.csv}")
    if args.plot:
        from platvib.plot import bode

        bode(
            [resp],
            labels=[f"{spec.name} {lin.variant}"],
            path=args.plot,
            title=f"{spec.name}: {lin.input_name} -> {args.output}",
        )
        info(args, f"wrote {args.plot}")
    if args.json:
        emit_json(resp.to_dict())
    else:
        peak, at = resp.peak()
        print(
            f"{lin.input_name} -> {args.output} [{resp.units[0]}], {freq.size} points "
            f"{freq[0]:g}-{freq[-1]:g} Hz: peak {peak:.6g} at {at:.4g} Hz"
        )
        if not args.csv and not args.plot:
            print(f"{'f [Hz]':>10} {'|H|':>12} {'dB':>9} {'phase [deg]':>12}")
            mag, db, ph = resp.magnitude(), resp.magnitude_db(), resp.phase_deg()
            for i in range(freq.size):
                print(f"{freq[i]:10.4f} {mag[i]:12.6g} {db[i]:9.3f} {ph[i]:12.3f}")
    return 0
