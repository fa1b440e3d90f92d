"""The HTML report of each command (``--html FILE``): what it computed, as a page.

Every table is built from the same JSON document the command writes (``summary.json``
for ``analyze``, the ``--json`` document otherwise), which the page also embeds verbatim
(``<script type="application/json" id="summary">``): the numbers a reader sees are the
numbers of the files.

To add a report to a command: build a :class:`~platvib.report.page.Report`, add tables
(:meth:`~platvib.report.page.Report.table`, headers with units), figures
(:mod:`platvib.report.figures`) and the document (:meth:`~platvib.report.page.Report.data`),
and ``write`` it; or call :func:`simple_report`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from platvib.report.command import COMMAND_ARGV
from platvib.report.figures import Curve, bode_figure, heatmap_figure, mode_animation
from platvib.report.page import Report

__all__ = [
    "analyze_report",
    "frf_report",
    "isolate_report",
    "map_report",
    "modes_report",
    "simple_report",
    "verify_report",
]

#: Modes drawn in 3-D by default (the first ones).
ANIMATED_MODES = 6


def _command(argv: Sequence[str] | None) -> str | None:
    import shlex
    import sys

    if argv is None:
        argv = COMMAND_ARGV.get()
    argv = sys.argv[1:] if argv is None else argv
    return "platvib " + " ".join(shlex.quote(a) for a in argv) if argv else None


def _modes_section(rep: Report, summary: dict, result, *, indices=None, label: str = "") -> None:
    """Modes table (from the ``modes --json`` document) and the 3-D animation of the shapes.

    Args:
        rep: The report.
        summary: ``Modes.summary()`` (the numbers shown).
        result: The :class:`platvib.analysis.modes.Modes` (for the drawings).
        indices: Modes to animate, 0-based (default the first ones).
        label: Variant label for the headings.
    """
    n = len(summary["natural_frequencies_hz"])
    rows = [
        [
            i + 1,
            summary["natural_frequencies_hz"][i],
            summary["damped_frequencies_hz"][i],
            summary["damping_ratios"][i],
            summary["effective_mass_fraction"][i],
            summary["effective_mass_kg"][i],
            summary["dominant_dof"][i],
        ]
        for i in range(n)
    ]
    rep.table(
        [
            "mode",
            "f_n [Hz]",
            "f_d [Hz]",
            "zeta [-]",
            "m_eff [-]",
            "m_eff [kg]",
            "dominant DOF",
        ],
        rows,
        caption=f"{label}modes: undamped natural frequencies, damped frequencies and damping "
        "ratios, effective mass for vertical ground motion",
        name=f"modes-{summary['variant']}",
        digits=8,
    )
    sag = summary["static_sag_m"]
    rep.table(
        ["", "x [mm]", "y [mm]", "z [mm]"],
        [
            ["static tool sag (joint compliance)"] + [1e3 * v for v in sag],
            ["static tool sag (all springs)"] + [1e3 * v for v in summary["total_sag_m"]],
        ],
        name=f"sag-{summary['variant']}",
    )
    indices = list(range(min(ANIMATED_MODES, n))) if indices is None else list(indices)
    fig = mode_animation(
        result, indices, title=f"{label}mode shapes in 3-D (choose a mode, press play)"
    )
    rep.figure(
        fig,
        caption="Displacements are the mass-normalised mode shape times the factor in the "
        "legend. Grey dashed: at rest. The bodies move rigidly with their frames (platform, "
        "unsprung body), the mounts stretch between them, the diamond is the tool.",
    )


def analyze_report(
    spec, q, summary: dict, results, responses, *, argv=None, summary_file: str | None = None
) -> Report:
    """The report of ``platvib analyze``: Bode diagrams, peaks, modes, 3-D shapes.

    Args:
        spec: The model.
        q: Arm configuration [rad or m].
        summary: The analyze summary (``summary.json``), without private keys.
        results: ``Modes`` per variant.
        responses: ``FrequencyResponse`` per variant (same order).
        argv: Command-line arguments shown (default ``sys.argv[1:]``).
        summary_file: Path of the ``summary.json`` the page mirrors (shown).
    """
    rep = Report(f"platvib analyze: {spec.name}", model=spec, q=q, command=_command(argv))
    if summary_file:
        rep.text(f"The tables hold the numbers of {summary_file} (embedded below).", note=True)
    outputs = responses[0].outputs
    for name in outputs:
        curves = []
        for res, resp in zip(results, responses):
            v = res.linear.variant
            peak = summary["variants"][v]["peaks"][name]
            i = resp._index(name)
            drawn = resp.drawing()  # densified around the modes, through the true peaks
            what = "band edge (not a resonance)" if peak.get("at_band_edge") else "peak"
            curves.append(
                Curve(
                    label=_variant_label(res.linear),
                    frequency_hz=drawn.frequency_hz,
                    response=drawn.response[i],
                    units=resp.units[i],
                    markers=((peak["frequency_hz"], peak["magnitude"], what),),
                )
            )
        rep.heading(f"Ground -> {name}")
        rep.figure(
            bode_figure(curves, title=f"{spec.name}: ground -> {name}", output=name),
            caption="Hover for values; click a legend entry or a button to toggle a variant. "
            "x: the true maximum over the band (from the model, not a grid sample).",
        )
    rows = []
    for res, resp in zip(results, responses):
        v = res.linear.variant
        for name, p in summary["variants"][v]["peaks"].items():
            unit = resp.units[resp._index(name)]
            rows.append(
                [
                    v,
                    name,
                    unit,
                    p["magnitude"],
                    p["frequency_hz"],
                    bool(p.get("at_band_edge")),
                    p["grid_magnitude"],
                    p["grid_frequency_hz"],
                ]
            )
    rep.heading("Peaks")
    rep.table(
        [
            "variant",
            "output",
            "unit",
            "peak |H| [unit]",
            "at [Hz]",
            "at the band's edge",
            "grid peak |H| [unit]",
            "grid at [Hz]",
        ],
        rows,
        name="peaks",
        digits=8,
    )
    for res in results:
        v = res.linear.variant
        rep.heading(f"Modes: {_variant_label(res.linear)}")
        _modes_section(rep, summary["variants"][v], res, label=f"{v}: ")
    rep.data("summary", summary, show=True)
    return rep


def _variant_label(lin) -> str:
    kind = "rigid wheels" if lin.variant == "rigid" else "with isolator"
    return f"{kind} (input {lin.input_name})"


def modes_report(spec, q, summary: dict, result, *, indices=None, argv=None) -> Report:
    """The report of ``platvib modes``: modes table, static sag, 3-D shapes.

    Args:
        spec: The model.
        q: Arm configuration [rad or m].
        summary: ``Modes.summary()`` (the ``modes --json`` document).
        result: The ``Modes``.
        indices: Modes to animate, 0-based (default the first ones).
        argv: Command-line arguments shown (default ``sys.argv[1:]``).
    """
    rep = Report(
        f"platvib modes: {spec.name} ({result.linear.variant})",
        model=spec,
        q=q,
        command=_command(argv),
    )
    rep.heading(f"Modes: {_variant_label(result.linear)}")
    _modes_section(rep, summary, result, indices=indices)
    rep.data("summary", summary, show=True)
    return rep


def frf_report(spec, q, doc: dict, resp, *, argv=None) -> Report:
    """The report of ``platvib frf``: the Bode diagram and the response table.

    Args:
        spec: The model.
        q: Arm configuration [rad or m].
        doc: ``FrequencyResponse.to_dict()`` (the ``frf --json`` document).
        resp: The ``FrequencyResponse``.
        argv: Command-line arguments shown (default ``sys.argv[1:]``).
    """
    rep = Report(
        f"platvib frf: {spec.name}: {doc['input']} -> {doc['output']}",
        model=spec,
        q=q,
        command=_command(argv),
    )
    i = resp._index(doc["output"])
    rep.heading(f"{doc['input']} -> {doc['output']} [{doc['units']}]")
    drawn = resp.drawing()
    curve = Curve(spec.variant, drawn.frequency_hz, drawn.response[i], resp.units[i])
    rep.figure(
        bode_figure(
            [curve], title=f"{spec.name}: {doc['input']} -> {doc['output']}", output=doc["output"]
        )
    )
    u = doc["units"]
    rows = [
        [f, m, p, re, im]
        for f, m, p, re, im in zip(
            doc["frequency_hz"], doc["magnitude"], doc["phase_deg"], doc["real"], doc["imag"]
        )
    ]
    rep.table(
        ["frequency [Hz]", f"|H| [{u}]", "phase [deg]", f"Re H [{u}]", f"Im H [{u}]"],
        rows,
        name="frf",
        digits=8,
    )
    rep.data("summary", doc)
    return rep


def isolate_report(design, doc: dict, *, argv=None) -> Report:
    """The report of ``platvib isolate``: Bode overlay and the before/after table.

    Args:
        design: The ``IsolatorDesign``.
        doc: ``design.to_dict()`` (the ``isolate --json`` document).
        argv: Command-line arguments shown (default ``sys.argv[1:]``).
    """
    p = design.problem
    rep = Report(f"platvib isolate: {p.spec.name}", model=p.spec, command=_command(argv))
    rigid, current, recommended = (None if r is None else r.drawing() for r in design.responses())
    curves = [
        Curve("rigid wheels", rigid.frequency_hz, rigid.response[0], rigid.units[0], dash="dash")
    ]
    if current is not None:
        b = design.before
        curves.append(
            Curve(
                f"current: k {b.stiffness:.4g} N/m, zeta {b.damping_ratio:.3g}",
                current.frequency_hz,
                current.response[0],
                current.units[0],
            )
        )
    a = design.after
    curves.append(
        Curve(
            f"recommended: k {a.stiffness:.4g} N/m, zeta {a.damping_ratio:.3g}",
            recommended.frequency_hz,
            recommended.response[0],
            recommended.units[0],
        )
    )
    rep.heading(f"Ground -> {p.output} at configuration {design.worst_configuration!r}")
    rep.figure(bode_figure(curves, title=f"{p.spec.name}: ground -> {p.output}", output=p.output))
    rep.heading("Design")
    rows = [[k, _cell(v)] for k, v in _flatten(doc) if k != "files"]
    rep.table(["quantity (SI units: m, N/m, N s/m, Hz, m/s^2)", "value"], rows, name="design")
    rep.data("summary", doc)
    return rep


def map_report(
    grid, x: str, y: str, value: str, *, manifest: dict, units: dict, argv=None
) -> Report:
    """The report of ``platvib map``: the heat map with hover values.

    Args:
        grid: ``pandas.DataFrame``, index the y values, columns the x values.
        x: Column joint.
        y: Row joint.
        value: The mapped quantity.
        manifest: The sweep's manifest.
        units: Joint units by name.
        argv: Command-line arguments shown.
    """
    rep = Report(f"platvib map: {value} of {manifest.get('model')}", command=_command(argv))
    xl = f"{x} [{units.get(x, '')}]" if units.get(x) else x
    yl = f"{y} [{units.get(y, '')}]" if units.get(y) else y
    rep.figure(
        heatmap_figure(
            grid.columns.to_numpy(dtype=float),
            grid.index.to_numpy(dtype=float),
            grid.to_numpy(dtype=float),
            x_label=xl,
            y_label=yl,
            value_label=value,
            title=f"{value} over {x} and {y}",
        )
    )
    rep.data("manifest", manifest, show=True)
    return rep


def verify_report(spec, q, doc: dict, analytic, est, *, argv=None) -> Report:
    """The report of ``platvib verify``: analytic and simulated responses, the error table.

    Args:
        spec: The model.
        q: Arm configuration [rad or m].
        doc: The ``verify --json`` document.
        analytic: The analytic ``FrequencyResponse``.
        est: The ``SinestreamResult``.
        argv: Command-line arguments shown (default ``sys.argv[1:]``).
    """
    rep = Report(f"platvib verify: {spec.name}", model=spec, q=q, command=_command(argv))
    for c, name in enumerate(est.outputs):
        drawn = analytic.drawing()
        ha = drawn.response[drawn._index(name)]
        curves = [
            Curve("analytic", drawn.frequency_hz, ha, est.units[c]),
            Curve(
                "sinestream (simulated)",
                est.frequency_hz,
                est.response[c],
                est.units[c],
                mode="markers",
            ),
        ]
        rep.heading(f"{est.input_name} -> {name}")
        rep.figure(bode_figure(curves, title=f"{spec.name}: {name}", output=name))
    rows = [
        [
            name,
            p["max_rel_error"],
            p["max_phase_error_deg"],
            p["compared"],
            p["peak_hz_analytic"],
            p["peak_hz_simulated_grid"],
            p["max_harmonic_ratio"],
        ]
        for name, p in doc["outputs"].items()
    ]
    rep.table(
        [
            "output",
            "|dH|/|H| [-]",
            "phase error [deg]",
            "points",
            "true peak, analytic [Hz]",
            "largest simulated grid point [Hz]",
            "max harmonic ratio [-]",
        ],
        rows,
        name="verify",
    )
    rep.data("summary", doc, show=True)
    return rep


def simple_report(title: str, doc: dict, *, figures=(), model=None, q=None, argv=None) -> Report:
    """A report of any command: its JSON document as a table, Plotly figures above it.

    Args:
        title: Page title.
        doc: The command's JSON document (flattened into a table; units in its keys).
        figures: ``plotly.graph_objects.Figure`` objects.
        model: The model (provenance), or None.
        q: Arm configuration, or None.
        argv: Command-line arguments shown.
    """
    rep = Report(title, model=model, q=q, command=_command(argv))
    for fig in figures:
        rep.figure(fig)
    rep.table(["quantity", "value"], [[k, _cell(v)] for k, v in _flatten(doc)], name="summary")
    rep.data("summary", doc, show=True)
    return rep


def _flatten(doc: Any, prefix: str = "") -> list[tuple[str, Any]]:
    """``(dotted key, scalar or short list)`` pairs of a JSON document."""
    out: list[tuple[str, Any]] = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _flatten(v, f"{prefix}.{k}" if prefix else str(k))
        return out
    return [(prefix, doc)]


def _cell(v: Any):
    from platvib.report.page import format_number

    if isinstance(v, (list, tuple)):
        if len(v) > 12:
            return f"[{len(v)} values]"
        return ", ".join(format_number(x) for x in v)
    return v
