"""``platvib analyze``: the main job.

Modes of the rigid and the isolated variant at the configuration, their Bode
diagrams (theta6 — the last joint — and ee_z over 1-100 Hz, 100 points, as the
seed paper's Fig. 3) and a summary, printed and written to ``--out``.
"""

from __future__ import annotations

from pathlib import Path

from platvib.commands._common import add_model_args, emit_json, info, load


def register(sub) -> None:
    p = sub.add_parser(
        "analyze",
        help="the main job: modes and Bode diagrams, rigid and isolated",
        description=__doc__,
    )
    add_model_args(p)
    p.add_argument(
        "--out",
        default="platvib-out",
        metavar="DIR",
        help="output directory (default: platvib-out/)",
    )
    p.add_argument("--fmin", type=float, default=1.0, help="lowest frequency [Hz] (default 1)")
    p.add_argument("--fmax", type=float, default=100.0, help="highest frequency [Hz] (default 100)")
    p.add_argument("--points", type=int, default=100, help="number of frequencies (default 100)")
    p.set_defaults(func=run)


def analyze(
    spec,
    q,
    *,
    out: str | Path | None,
    fmin_hz: float = 1.0,
    fmax_hz: float = 100.0,
    points: int = 100,
) -> dict:
    """The main job as a function: returns the summary and writes files to ``out``."""
    from platvib.frf import frequency_grid, frf
    from platvib.linear import linearize
    from platvib.modes import modes

    freq = frequency_grid(fmin_hz, fmax_hz, points)
    variants = [spec.rigid()] + ([spec] if spec.isolator is not None else [])
    joint = spec.joint_names[-1]
    outputs = (joint, "ee_z")
    summary = {
        "model": spec.name,
        "gravity": spec.gravity > 0,
        "q": dict(zip(spec.joint_names, q)),
        "variants": {},
        "files": [],
    }
    responses = []
    results = []
    for variant in variants:
        lin = linearize(variant, q)
        res = modes(lin)
        resp = frf(lin, outputs, freq)
        results.append(res)
        responses.append(resp)
        entry = res.summary()
        entry["peaks"] = {
            name: dict(zip(("magnitude", "frequency_hz"), resp.peak(name))) for name in outputs
        }
        summary["variants"][lin.variant] = entry
    if out is not None:
        import json

        from platvib.plot import bode

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        labels = [
            ("rigid wheels" if r.linear.variant == "rigid" else "with isolator")
            + f" (input {r.linear.input_name})"
            for r in results
        ]
        for name in outputs:
            path = out / f"bode_{name}.png"
            bode(responses, labels, output=name, path=path, title=f"{spec.name}: ground -> {name}")
            summary["files"].append(str(path))
            for r, resp in zip(results, responses):
                csv = out / f"frf_{r.linear.variant}_{name}.csv"
                resp.write_csv(csv, name)
                summary["files"].append(str(csv))
        (out / "summary.json").write_text(json.dumps(summary, indent=1, allow_nan=True) + "\n")
        summary["files"].append(str(out / "summary.json"))
    summary["_results"] = results
    return summary


def run(args) -> int:
    from platvib.commands.modes import format_modes

    spec, q = load(args)
    summary = analyze(
        spec, q, out=args.out, fmin_hz=args.fmin, fmax_hz=args.fmax, points=args.points
    )
    results = summary.pop("_results")
    if args.json:
        emit_json(summary)
        return 0
    for res in results:
        print(format_modes(res))
        entry = summary["variants"][res.linear.variant]
        for name, peak in entry["peaks"].items():
            print(
                f"peak |{res.linear.input_name} -> {name}| = {peak['magnitude']:.5g} "
                f"at {peak['frequency_hz']:.4g} Hz"
            )
        print()
    for f in summary["files"]:
        info(args, f"wrote {f}")
    return 0
