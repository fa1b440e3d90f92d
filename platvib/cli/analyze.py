"""``platvib analyze``: the main job.

Modes of the rigid and the isolated variant at the configuration, their Bode
diagrams (theta6 — the last joint — and ee_z over 1-100 Hz, 100 points, as the
seed paper's Fig. 3) and a summary, printed and written to ``--out``.
"""

from __future__ import annotations

from pathlib import Path

from platvib.cli.common import (
    add_frequency_args,
    add_html_arg,
    add_model_args,
    check_linear,
    emit_json,
    info,
    load,
)
from platvib.textsafe import terminal

__all__ = ["analyze", "register", "run"]


def register(sub) -> None:
    p = sub.add_parser(
        "analyze",
        help="the main job: modes and Bode diagrams, rigid and isolated",
        description=__doc__,
    )
    add_model_args(p)
    add_html_arg(p)
    p.add_argument(
        "--out",
        default="platvib-out",
        metavar="DIR",
        help="output directory (default: platvib-out/)",
    )
    add_frequency_args(p, log=None)
    p.add_argument(
        "--arm",
        metavar="NAMES",
        help="compare arms from their URDF on MODEL's platform: comma-separated arm names "
        "(built-in arm models: ur3, ur5, ur10, panda, kinova, xarm7, z1, so101), paths of "
        "model files with an [arm] table, or 'all'; one line per arm",
    )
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
    from platvib.analysis.frf import frequency_grid, frf
    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes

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
        entry["peaks"] = {}
        for name in outputs:
            grid = resp.magnitude(name)
            i_grid = int(grid.argmax())
            peak = resp.peak_info(name)  # the true maximum over the band, from the model
            entry["peaks"][name] = {
                **peak.to_dict(),
                "text": peak.describe(resp.units[resp._index(name)]),
                "grid_magnitude": float(grid[i_grid]),
                "grid_frequency_hz": float(freq[i_grid]),
            }
        summary["variants"][lin.variant] = entry
    if out is not None:
        _write_files(Path(out), spec.name, outputs, results, responses, summary)
    summary["_results"] = results
    summary["_responses"] = responses
    return summary


def _write_files(out: Path, name: str, outputs, results, responses, summary: dict) -> None:
    """analyze's files in ``out``: Bode diagrams, CSV, mode shapes, summary.json."""
    import json

    from platvib.plot import bode_files, mode_shape_files

    out.mkdir(parents=True, exist_ok=True)
    labels = [
        ("rigid wheels" if r.linear.variant == "rigid" else "with isolator")
        + f" (input {r.linear.input_name})"
        for r in results
    ]
    jobs = [(o, out / f"bode_{o}.png", f"{name}: ground -> {o}") for o in outputs]
    for output, path in zip(outputs, bode_files(responses, labels, jobs)):
        summary["files"].append(str(path))
        for r, resp in zip(results, responses):
            csv = out / f"frf_{r.linear.variant}_{output}.csv"
            resp.write_csv(csv, output)
            summary["files"].append(str(csv))
    variants = [r.linear.variant for r in results]
    jobs = [
        (r, out / f"modes_{v}.png", f"{name} ({v}): mode shapes") for r, v in zip(results, variants)
    ]
    summary["files"] += [str(path) for path in mode_shape_files(jobs)]
    from platvib.fileio import atomic_write

    with atomic_write(out / "summary.json", "w", field="--out") as fh:
        fh.write(json.dumps(summary, indent=1, allow_nan=True) + "\n")
    summary["files"].append(str(out / "summary.json"))


def _compare_arms(
    spec,
    arms,
    *,
    config: str | None = None,
    fmin_hz: float = 1.0,
    fmax_hz: float = 100.0,
    points: int = 100,
) -> list[dict]:
    """First frequencies and peak tool transmissibility of arms mounted on ``spec``'s platform.

    Args:
        spec: The model whose platform, isolator and gravity carry the arms.
        arms: Arm model names (built-in) or paths of model files with an ``[arm]`` table.
        config: Configuration name of each arm's model (default: ``"default"``).
        fmin_hz: Lowest frequency of the transmissibility grid [Hz].
        fmax_hz: Highest frequency [Hz].
        points: Number of frequencies.

    Returns:
        One dict per arm: ``arm``, ``dof``, ``arm_mass_kg``, per variant (``rigid``,
        ``isolated``) ``f1_hz`` and ``peak_ee_z`` / ``peak_ee_z_hz`` (|ee_z / input| [m/m]),
        and ``warnings`` (suspicious URDF data).
    """
    import warnings

    from platvib.analysis.frf import frequency_grid, frf
    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes
    from platvib.errors import SpecError
    from platvib.model.arm import mount
    from platvib.model.spec import load_model

    freq = frequency_grid(fmin_hz, fmax_hz, points)
    rows = []
    for name in arms:
        if str(name).lower().endswith(".urdf"):
            raise SpecError(
                "give a model file with an [arm] table (urdf = ..., stiffness, damping), "
                "not the URDF itself",
                file=str(name),
                field="--arm",
            )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arm_model = load_model(name)
        if arm_model.arm is None:
            raise SpecError("not an arm from a URDF (no [arm] table)", file=name, field="--arm")
        mounted = mount(spec, arm_model.arm, arm_model.configurations)
        q = mounted.configuration(config)
        row = {
            "arm": arm_model.name,
            "dof": len(mounted.joints),
            "arm_mass_kg": arm_model.arm.mass,
            "q": dict(zip(mounted.joint_names, q)),
            "warnings": list(arm_model.arm.warnings),
        }
        variants = [mounted.rigid()] + ([mounted] if mounted.isolator is not None else [])
        for variant in variants:
            lin = linearize(variant, q)
            res = modes(lin)
            peak = frf(lin, ("ee_z",), freq).peak_info("ee_z")  # true maximum over the band
            row[lin.variant] = {
                "f1_hz": float(res.natural_frequencies_hz[0]),
                "peak_ee_z": peak.magnitude,
                "peak_ee_z_hz": peak.frequency_hz,
                "peak_ee_z_at_band_edge": peak.at_band_edge,
                "input": lin.input_name,
            }
        rows.append(row)
    return rows


def _format_arm_table(rows: list[dict]) -> str:
    """The comparison as a text table, one line per arm."""
    head = (
        f"{'arm':<10} {'dof':>3} {'mass [kg]':>9} {'f1 rigid [Hz]':>13} {'f1 isol. [Hz]':>13} "
        f"{'peak|ee_z| rigid [m/m]':>23} {'at [Hz]':>7} {'peak|ee_z| isol. [m/m]':>23} "
        f"{'at [Hz]':>7} {'warn':>4}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        rig, iso = r.get("rigid", {}), r.get("isolated", {})

        def num(d: dict, key: str, fmt: str) -> str:
            return format(d[key], fmt) if key in d else "-"

        def at(d: dict) -> str:
            if "peak_ee_z_hz" not in d:
                return f"{'-':>7}"
            edge = d.get("peak_ee_z_at_band_edge", False)
            return f"{d['peak_ee_z_hz']:.3g}{'*' if edge else ''}".rjust(7)

        lines.append(
            f"{r['arm']:<10} {r['dof']:>3d} {r['arm_mass_kg']:>9.3g} "
            f"{num(rig, 'f1_hz', '13.4g')} {num(iso, 'f1_hz', '13.4g')} "
            f"{num(rig, 'peak_ee_z', '23.4g')} {at(rig)} "
            f"{num(iso, 'peak_ee_z', '23.4g')} {at(iso)} "
            f"{len(r['warnings']):>4d}"
        )
    if any(r.get(v, {}).get("peak_ee_z_at_band_edge") for r in rows for v in ("rigid", "isolated")):
        lines.append("* the band's edge: |ee_z| still rising there, not a resonance")
    return "\n".join(lines)


def _run_arms(args) -> int:
    import sys

    from platvib.errors import ArgumentError
    from platvib.model.arm import shipped_arms
    from platvib.model.spec import load_model

    names = [a.strip() for a in args.arm.split(",") if a.strip()]
    if names == ["all"]:
        names = shipped_arms()
    if not names:
        raise ArgumentError("give arm names, or 'all'", field="--arm")
    if args.q:
        raise ArgumentError("--q does not apply to several arms: use --config", field="--q")
    spec = load_model(args.model)
    if args.rigid:
        spec = spec.rigid()
    if args.no_gravity:
        spec = spec.without_gravity()
    rows = _compare_arms(
        spec, names, config=args.config, fmin_hz=args.fmin, fmax_hz=args.fmax, points=args.points
    )
    for r in rows:
        for text in r["warnings"]:
            sys.stderr.write(terminal(f"warning: {r['arm']}: {text}") + "\n")
    doc = {"model": spec.name, "gravity": spec.gravity > 0, "arms": rows, "files": []}
    if args.out:
        doc["files"] = _write_arm_files(Path(args.out), doc)
    if args.json:
        emit_json(doc)
    else:
        print(
            f"arms on the platform of model {spec.name!r} "
            f"(peak |ee_z|: the true maximum over {args.fmin:g}-{args.fmax:g} Hz)"
        )
        print(_format_arm_table(rows))
        for f in doc["files"]:
            info(args, f"wrote {f}")
    return 0


def _write_arm_files(out: Path, doc: dict) -> list[str]:
    """The comparison of ``analyze --arm`` in ``out``: ``arms.json`` (the JSON document) and
    ``arms.csv`` (one row per arm); returns the files written."""
    import csv
    import json

    from platvib.fileio import atomic_write

    columns = ["arm", "dof", "arm_mass_kg"]
    keys = ("f1_hz", "peak_ee_z", "peak_ee_z_hz", "peak_ee_z_at_band_edge")
    columns += [f"{v}_{k}" for v in ("rigid", "isolated") for k in keys]
    with atomic_write(out / "arms.csv", "w", newline="", field="--out") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in doc["arms"]:
            cells = [r["arm"], r["dof"], r["arm_mass_kg"]]
            cells += [r.get(v, {}).get(k, "") for v in ("rigid", "isolated") for k in keys]
            w.writerow(cells)
    files = [str(out / "arms.json"), str(out / "arms.csv")]
    with atomic_write(out / "arms.json", "w", field="--out") as fh:
        fh.write(json.dumps({**doc, "files": files}, indent=1, allow_nan=True) + "\n")
    return files


def _html(args, spec, q, summary, results, responses) -> None:
    """The HTML report, its tables from the summary.json just written."""
    import json

    from platvib.report.pages import analyze_report

    path = Path(args.out) / "summary.json" if args.out else None
    doc = json.loads(path.read_text()) if path else summary
    rep = analyze_report(spec, q, doc, results, responses, summary_file=path and str(path))
    info(args, f"wrote {rep.write(args.html)}")


def run(args) -> int:
    from platvib.cli.modes import format_modes

    if getattr(args, "arm", None):
        return _run_arms(args)
    spec, q = load(args)
    from platvib.analysis.linear import linearize

    check_linear(args, linearize(spec, q))
    summary = analyze(
        spec, q, out=args.out, fmin_hz=args.fmin, fmax_hz=args.fmax, points=args.points
    )
    results = summary.pop("_results")
    responses = summary.pop("_responses")
    if args.html:
        _html(args, spec, q, summary, results, responses)
    if args.json:
        emit_json(summary)
        return 0
    for res in results:
        print(format_modes(res))
        entry = summary["variants"][res.linear.variant]
        for name, peak in entry["peaks"].items():
            print(
                f"|{res.linear.input_name} -> {name}|: {peak['text']} (largest grid sample: "
                f"{peak['grid_magnitude']:.5g} at {peak['grid_frequency_hz']:.4g} Hz)"
            )
        print()
    for f in summary["files"]:
        info(args, f"wrote {f}")
    return 0
