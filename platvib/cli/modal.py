"""``platvib modal``: modal parameters of a measured record (input-output or output only).

``platvib modal RECORD.csv --outputs a1,a2,a3 [--inputs f1] [--band 5,70]`` reads a CSV
with a header (a time column, the forces, the responses), checks it, and finds the modes
in the band automatically: with ``--inputs``, pLSCF (PolyMAX) on the H1 FRFs (or
``--estimator h2|hv``) with LSFD shapes; without, SSI-cov on the outputs (operational
modal analysis). Each mode has its natural frequency ``|lambda| / 2 pi``, damped
frequency, damping ratio, their standard deviations (jackknife over the data), the complex
shape at the outputs and its MPC.
``--model MODEL --config NAME|--q ... --sensors a1=ee_z,a2=theta3`` pairs the measured modes
with the model's by MAC; ``--to-identify FILE.csv`` then appends the rows ``platvib
identify`` reads. ``--plot`` draws the stabilisation diagram above the FRF sum (and the
measured against the synthesised FRFs for input-output).
"""

from __future__ import annotations

from platvib.cli.common import (
    add_html_arg,
    add_model_args,
    emit_json,
    info,
    parse_floats,
    warn,
    write_html,
)

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser(
        "modal",
        help="modal parameters (frequency, damping, shape, std) of a measured record",
        description=__doc__,
    )
    p.add_argument("record", metavar="RECORD.csv", help="CSV with a header row")
    p.add_argument("--outputs", required=True, metavar="A1,...", help="response columns")
    p.add_argument("--inputs", metavar="F1,...", help="force columns (none: output only)")
    p.add_argument("--time", default="t", metavar="NAME", help="time column [s] (default t)")
    p.add_argument(
        "--band",
        metavar="LO,HI",
        help="frequency band [Hz] (default: 100 periods / record length to 0.4 x the sample rate)",
    )
    p.add_argument(
        "--method",
        choices=("auto", "plscf", "hammer", "ssi-cov", "ssi-data"),
        default="auto",
        help="auto (default): plscf with --inputs, ssi-cov without; hammer: impact hits "
        "(per-hit averaging, double hits and overloads rejected); ssi-data: data-driven SSI",
    )
    p.add_argument(
        "--estimator",
        choices=("h1", "h2", "hv"),
        help="FRF estimator with --inputs (default h1: noise on the outputs; h2: noise on the "
        "force; hv: on both; h2 and hv need one input)",
    )
    p.add_argument(
        "--no-refine",
        action="store_true",
        help="output only: SSI-cov's modes as the subspace gives them, without their Whittle "
        "maximum-likelihood refinement (on by default; about 0.5 s more a 600 s record)",
    )
    p.add_argument("--plot", metavar="FILE.png|svg|pdf", help="stabilisation diagram and FRFs")
    add_html_arg(p)
    m = p.add_argument_group("into the model")
    m.add_argument("--model", help="model name or file to pair the modes with")
    m.add_argument("--sensors", metavar="A1=OUT,...", help="channel = model output (ee_z, theta3)")
    m.add_argument("--to-identify", metavar="FILE.csv", help="append rows for platvib identify")
    add_model_args(m, model=False)
    p.set_defaults(func=run)


def _names(text: str | None, field: str) -> list[str]:
    from platvib.errors import ArgumentError

    if not text:
        return []
    names = [n.strip() for n in text.split(",")]
    if any(not n for n in names):
        raise ArgumentError(f"empty channel name in {text!r}", field=field)
    return names


def run(args) -> int:
    from platvib.apps.modal import analyse
    from platvib.apps.modal.records import read_record
    from platvib.errors import ArgumentError

    outputs = _names(args.outputs, "--outputs")
    inputs = _names(args.inputs, "--inputs")
    band = parse_floats(args.band, "--band") if args.band else None
    if band is not None and (len(band) != 2 or not 0 <= band[0] < band[1]):
        raise ArgumentError(f"expected LO,HI with 0 <= LO < HI, got {args.band!r}", field="--band")
    if (args.sensors or args.to_identify) and not args.model:
        raise ArgumentError("--sensors and --to-identify need --model", field="--model")
    if args.model and not args.sensors:
        raise ArgumentError("--model needs --sensors CHANNEL=OUTPUT,...", field="--sensors")
    if args.estimator and not inputs:
        raise ArgumentError("--estimator needs --inputs (it chooses the FRF)", field="--estimator")
    if args.estimator and args.method in ("ssi-cov", "ssi-data"):
        raise ArgumentError(
            f"--estimator does not apply to the output-only method {args.method}",
            field="--estimator",
        )
    if args.estimator and len(inputs) > 1 and args.estimator != "h1":
        raise ArgumentError(
            f"the {args.estimator} estimator needs one input (given {len(inputs)}); use h1",
            field="--estimator",
        )
    if args.no_refine and inputs:
        raise ArgumentError(
            "--no-refine applies to output-only analysis (without --inputs)", field="--no-refine"
        )
    rec = read_record(
        args.record, outputs, inputs, args.time, band_hz=band, per_hit=args.method == "hammer"
    )
    if band is None:
        duration = rec.outputs.shape[1] / rec.fs
        band = (100.0 / duration, 0.4 * rec.fs)
    names = {"h1": "H1", "h2": "H2", "hv": "Hv"}
    options = {"estimator": names[args.estimator]} if args.estimator else {}
    if args.no_refine:
        options["refine"] = False
    result = analyse(rec.inputs, rec.outputs, rec.fs, band, args.method, **options)
    for line in result.warnings:
        warn(args, line)
    pairing = _into_model(args, result, outputs) if args.model else None
    if args.plot:
        from platvib.plot.modal import plot_modal

        info(args, f"wrote {plot_modal(result, args.plot, outputs)}")
    doc = {
        "method": result.method,
        "band_hz": list(result.band_hz),
        "sample_rate_hz": rec.fs,
        "modes": [_mode_doc(m, outputs, pairing, k) for k, m in enumerate(result.modes)],
        "warnings": list(result.warnings),
        "refined_modes": result.refined,
    }
    if args.html:
        from platvib.plot.modal import html_figures

        table = {**doc, "modes": {str(k + 1): m for k, m in enumerate(doc["modes"])}}
        write_html(
            args, "simple_report", "Modal analysis", table, figures=html_figures(result, outputs)
        )
    if args.json:
        emit_json(doc)
    else:
        _print(args, doc)
    return 0


def _mode_doc(m, outputs, pairing, k) -> dict:
    doc = {
        "frequency_hz": m.frequency_hz,
        "damped_frequency_hz": m.damped_frequency_hz,
        "damping_ratio": m.damping_ratio,
        "frequency_std_hz": m.frequency_std_hz,
        "damping_ratio_std": m.damping_ratio_std,
        "shape": {c: [float(v.real), float(v.imag)] for c, v in zip(outputs, m.shape)},
        "mpc": m.mpc,
    }
    if pairing is not None:
        doc["model_mode"] = pairing.model_mode[k]
        doc["model_frequency_hz"] = pairing.model_frequency_hz[k]
        doc["mac"] = pairing.mac[k]
    return doc


def _into_model(args, result, outputs):
    from platvib.analysis.linear import linearize
    from platvib.apps.modal.pairing import append_identify_rows, pair_modes, parse_sensor_map
    from platvib.cli.common import load

    sensors = parse_sensor_map(args.sensors, outputs)
    spec, q_arm = load(args)
    lin = linearize(spec, q_arm)
    pairing = pair_modes(result.modes, outputs, sensors, lin)
    for k, (mm, c) in enumerate(zip(pairing.model_mode, pairing.mac)):
        if c < 0.8:
            warn(
                args,
                f"measured mode {k + 1} ({result.modes[k].frequency_hz:.4g} Hz) pairs with model "
                f"mode {mm} at MAC {c:.2f} only: the pairing is uncertain",
            )
    if args.to_identify:
        n = append_identify_rows(args.to_identify, spec.joint_names, q_arm, result.modes, pairing)
        info(args, f"appended {n} rows to {args.to_identify}")
    return pairing


def _print(args, doc) -> None:
    refined, n = doc["refined_modes"], len(doc["modes"])
    how = f" ({refined} of {n} modes refined by maximum likelihood)" if refined else ""
    info(
        args,
        f"method {doc['method']}{how}, band {doc['band_hz'][0]:.4g}-{doc['band_hz'][1]:.4g} Hz",
    )
    info(args, "mode  frequency [Hz]          damping ratio [-]        MPC")
    for k, m in enumerate(doc["modes"], 1):
        line = (
            f"{k:>4}  {m['frequency_hz']:10.5g} +- {m['frequency_std_hz']:<9.2g}"
            f"{m['damping_ratio']:9.4g} +- {m['damping_ratio_std']:<9.2g} {m['mpc']:.3f}"
        )
        if "model_mode" in m:
            line += f"  model mode {m['model_mode']} ({m['model_frequency_hz']:.4g} Hz, "
            line += f"MAC {m['mac']:.2f})"
        info(args, line)
    if not doc["modes"]:
        info(args, "no physical mode found in the band")
