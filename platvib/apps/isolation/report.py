"""Figures of an isolator over the configurations, what a design makes worse, and the table.

Every report carries every metric whatever the objective: the true peak transmissibility
(and whether it sits at the band edge), the RMS displacement, the RMS acceleration, the
ISO 2631-1 W_k-weighted RMS acceleration, the 3-D RMS on a travelling profile (rocking
platforms with a speed) and the static sag. :func:`worsened` names the metrics a design makes
worse by more than :data:`WORSE_RATIO`; :func:`bound_notes` says which bounds hold the
answer; :func:`format_table` prints the before/after table of ``platvib isolate``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from platvib.apps.isolation.problem import METRICS, IsolatorProblem, mean_squares
from platvib.apps.isolation.truepeak import PeakSet
from platvib.model.spec import ModelSpec

__all__ = [
    "WORSE_RATIO",
    "DesignReport",
    "Figures",
    "Tradeoff",
    "bound_notes",
    "build_report",
    "direct_figures",
    "fast_figures",
    "format_table",
    "model_peak",
    "worsened",
]

#: A metric that grows by more than this fraction is named in a warning.
WORSE_RATIO = 0.2


@dataclass(frozen=True)
class DesignReport:
    """Figures of one isolator (or of rigid wheels) over the configurations (worst case).

    Attributes:
        label: ``rigid wheels``, ``current`` or ``recommended``.
        stiffness: Isolator stiffness [N/m] (None for rigid wheels).
        damping: Isolator damping [N s/m] (None for rigid wheels).
        damping_ratio: Isolator damping ratio on ``M[z_s, z_s]`` (None for rigid wheels).
        static_sag_m: Static isolator deflection under the sprung weight ``m g / k`` [m].
        isolator_frequency_hz: Lowest, over the configurations, natural frequency of the mode
            dominated by ``z_s`` [Hz] (None for rigid wheels).
        first_arm_frequency_hz: Lowest natural frequency of a mode dominated by an arm joint [Hz].
        peak_transmissibility: True peak of ``|ee_z / ground|`` over the band (the grid's
            largest samples refined with the model), worst configuration.
        peak_frequency_hz: Its frequency [Hz].
        peak_configuration: The configuration where it occurs.
        rms_displacement_m: Largest RMS tool (ee_z) displacement on the floor [m].
        rms_acceleration_m_s2: Largest RMS tool acceleration on the floor [m/s^2].
        rms_configuration: The configuration of the largest RMS displacement.
        rms_ee_x_m: RMS ``ee_x`` on the travelling profile [m], at ``rms_3d_configuration``
            (None for a heave model or without a speed).
        rms_ee_y_m: RMS ``ee_y`` there [m].
        rms_ee_z_m: RMS ``ee_z`` there [m].
        rms_3d_m: Largest 3-D RMS tool displacement ``sqrt(x^2 + y^2 + z^2)`` [m].
        rms_3d_configuration: The configuration where it occurs.
        wk_acceleration_m_s2: Largest ISO 2631-1 W_k-weighted RMS tool acceleration [m/s^2].
        peak_at_band_edge: The peak is the first or last frequency of the band (the response
            still rising there): not a resonance.
        rms_3d_acceleration_m_s2: Largest 3-D RMS tool acceleration on the travelling
            profile [m/s^2] (None for a heave model or without a speed).
    """

    label: str
    stiffness: float | None
    damping: float | None
    damping_ratio: float | None
    static_sag_m: float
    isolator_frequency_hz: float | None
    first_arm_frequency_hz: float | None
    peak_transmissibility: float
    peak_frequency_hz: float
    peak_configuration: str
    rms_displacement_m: float
    rms_acceleration_m_s2: float
    rms_configuration: str
    rms_ee_x_m: float | None = None
    rms_ee_y_m: float | None = None
    rms_ee_z_m: float | None = None
    rms_3d_m: float | None = None
    rms_3d_configuration: str | None = None
    wk_acceleration_m_s2: float = math.nan
    peak_at_band_edge: bool = False
    rms_3d_acceleration_m_s2: float | None = None

    def to_dict(self) -> dict:
        """JSON-ready dict (the dataclass fields)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True, eq=False)
class Tradeoff:
    """Best objective at each stiffness over the stiffness bounds (sag limit ignored).

    Attributes:
        stiffness: Stiffness values [N/m], ascending.
        static_sag_m: Static sag ``m g / k`` at each [m].
        damping_ratio: Best damping ratio at each (within the damping-ratio bounds).
        value: Best objective value at each.
        feasible: Whether each satisfies the sag limit.
    """

    stiffness: np.ndarray
    static_sag_m: np.ndarray
    damping_ratio: np.ndarray
    value: np.ndarray
    feasible: np.ndarray

    def to_dict(self) -> dict:
        """JSON-ready dict of lists."""
        return {f.name: getattr(self, f.name).tolist() for f in dataclasses.fields(self)}


# --------------------------------------------------------------------------- figures


@dataclass(frozen=True, eq=False)
class Figures:
    """Per-configuration figures of one isolator (arrays over the configurations).

    Attributes:
        peaks: True peaks.
        rms_d: RMS displacement [m].
        rms_a: RMS acceleration [m/s^2].
        rms_wk: W_k-weighted RMS acceleration [m/s^2].
        iso_f: Isolator-mode frequency [Hz] (None entries: none).
        arm_f: First arm-mode frequency [Hz] (None entries: none).
        tool_ms: Mean squares of the tool axes on the travelling profile ``(3, cfg)`` or None.
        tool_acc_ms: The same of the tool's acceleration [m^2/s^4] or None.
    """

    peaks: PeakSet
    rms_d: np.ndarray
    rms_a: np.ndarray
    rms_wk: np.ndarray
    iso_f: list
    arm_f: list
    tool_ms: np.ndarray | None
    tool_acc_ms: np.ndarray | None = None


def _mode_frequencies(lin) -> tuple[float | None, float | None]:
    """Lowest natural frequency of a ``z_s``-dominated mode and of an arm-dominated one."""
    from platvib.analysis.modes import dominant_dofs, modes

    res = modes(lin)
    dominant = dominant_dofs(res)
    names = res.linear.free_names
    arm = set(res.linear.spec.joint_names)
    freq = res.natural_frequencies_hz
    iso = [float(freq[i]) for i, d in enumerate(dominant) if names[d] == "z_s"]
    armf = [float(freq[i]) for i, d in enumerate(dominant) if names[d] in arm]
    return (min(iso) if iso else None), (min(armf) if armf else None)


def fast_figures(problem: IsolatorProblem, stiffness: float, damping: float) -> Figures:
    """The figures of an isolator by the low-rank fast path (mode frequencies from the models
    with the isolator block replaced).

    Args:
        problem: The prepared problem.
        stiffness: Isolator stiffness [N/m].
        damping: Isolator damping [N s/m].
    """
    ms = problem.mean_squares
    tool = None
    if problem.has_tool3d:
        h = problem.tool_responses(stiffness, damping)
        tool = (problem.tool_ms(h), problem.tool_ms(h, power=2))
    freqs = [_mode_frequencies(problem.linear_model(i, stiffness, damping)) for i in range(
        problem.n_configurations)]  # fmt: skip
    return Figures(
        peaks=problem.true_peaks(stiffness, damping),
        rms_d=np.sqrt(ms(stiffness, damping, 0)),
        rms_a=np.sqrt(ms(stiffness, damping, 2)),
        rms_wk=np.sqrt(ms(stiffness, damping, 2, weighted=True)),
        iso_f=[f[0] for f in freqs],
        arm_f=[f[1] for f in freqs],
        tool_ms=tool[0] if tool else None,
        tool_acc_ms=tool[1] if tool else None,
    )


def model_peak(lin, output: str, frequency_hz: np.ndarray) -> PeakSet:
    """True peak of one output of a linear model over the band of a grid (one row), by
    :func:`platvib.analysis.peaks.true_peak` (Newton ascent from the damped poles).

    Args:
        lin: The linear model.
        output: Output name.
        frequency_hz: Ascending grid spanning the band [Hz].
    """
    from platvib.analysis.peaks import true_peak

    p = true_peak(lin, output, float(frequency_hz[0]), float(frequency_hz[-1]))
    return PeakSet(
        value=np.array([p.magnitude]),
        frequency_hz=np.array([p.frequency_hz]),
        at_band_edge=np.array([p.at_band_edge]),
    )


def direct_figures(problem: IsolatorProblem, spec: ModelSpec) -> Figures:
    """The figures of the isolator of ``spec`` (or of its rigid wheels) by fresh
    linearisations on the problem's grids: any mounts, e.g. a model's unequal ones.

    Args:
        problem: The prepared problem (grids, floor, configurations).
        spec: The model to evaluate.
    """
    from platvib.analysis.frf import frf
    from platvib.analysis.linear import linearize

    omega, psd, w = problem._omega["rms"], problem.rms_psd, problem.rms_weights
    rows, figs = [], {k: [] for k in ("d", "a", "wk", "iso", "arm", "ms", "acc")}
    for q in problem.qs:
        lin = linearize(spec, q)
        rows.append(model_peak(lin, problem.output, problem.frequency_hz))
        hr = frf(lin, problem.output, problem.rms_frequency_hz).response
        figs["d"].append(mean_squares(hr, omega, psd, w, 0)[0])
        figs["a"].append(mean_squares(hr, omega, psd, w, 2)[0])
        figs["wk"].append(mean_squares(hr, omega, psd, w * problem.rms_wk2, 2)[0])
        fi, fa = _mode_frequencies(lin)
        figs["iso"].append(fi)
        figs["arm"].append(fa)
        if problem.has_tool3d:
            h3 = problem.direct_tool_responses(lin)
            figs["ms"].append(problem.tool_ms(h3))
            figs["acc"].append(problem.tool_ms(h3, power=2))
    peaks = PeakSet(*(np.concatenate([getattr(r, f) for r in rows]) for f in (
        "value", "frequency_hz", "at_band_edge")))  # fmt: skip
    return Figures(
        peaks=peaks,
        rms_d=np.sqrt(figs["d"]),
        rms_a=np.sqrt(figs["a"]),
        rms_wk=np.sqrt(figs["wk"]),
        iso_f=figs["iso"],
        arm_f=figs["arm"],
        tool_ms=np.array(figs["ms"]).T if figs["ms"] else None,
        tool_acc_ms=np.array(figs["acc"]).T if figs["acc"] else None,
    )


def _min_or_none(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return min(vals) if vals else None


def build_report(
    problem: IsolatorProblem, label: str, stiffness, damping, figures: Figures
) -> DesignReport:
    """A :class:`DesignReport` from per-configuration figures: the worst case over them.

    Args:
        problem: The prepared problem (names, sprung weight).
        label: ``rigid wheels``, ``current`` or ``recommended``.
        stiffness: Isolator stiffness [N/m] (None: rigid wheels).
        damping: Isolator damping [N s/m] (None: rigid wheels).
        figures: The per-configuration figures.
    """
    f = figures
    ip, ir = int(np.argmax(f.peaks.value)), int(np.argmax(f.rms_d))
    rigid = stiffness is None
    extra = {}
    if f.tool_ms is not None:
        total = f.tool_ms.sum(axis=0)
        i = int(np.argmax(total))
        extra = {
            "rms_ee_x_m": float(math.sqrt(f.tool_ms[0, i])),
            "rms_ee_y_m": float(math.sqrt(f.tool_ms[1, i])),
            "rms_ee_z_m": float(math.sqrt(f.tool_ms[2, i])),
            "rms_3d_m": float(math.sqrt(total[i])),
            "rms_3d_configuration": problem.names[i],
            "rms_3d_acceleration_m_s2": float(math.sqrt(f.tool_acc_ms.sum(axis=0).max())),
        }
    return DesignReport(
        label=label,
        stiffness=None if rigid else float(stiffness),
        damping=None if rigid else float(damping),
        damping_ratio=None if rigid else problem.damping_ratio(stiffness, damping),
        static_sag_m=0.0 if rigid else problem.static_sag(stiffness),
        isolator_frequency_hz=None if rigid else _min_or_none(f.iso_f),
        first_arm_frequency_hz=_min_or_none(f.arm_f),
        peak_transmissibility=float(f.peaks.value[ip]),
        peak_frequency_hz=float(f.peaks.frequency_hz[ip]),
        peak_configuration=problem.names[ip],
        rms_displacement_m=float(f.rms_d[ir]),
        rms_acceleration_m_s2=float(np.max(f.rms_a)),
        rms_configuration=problem.names[ir],
        wk_acceleration_m_s2=float(np.max(f.rms_wk)),
        peak_at_band_edge=bool(f.peaks.at_band_edge[ip]),
        **extra,
    )


# --------------------------------------------------------------------------- judgements


def metric_rows(problem: IsolatorProblem) -> list[tuple[str, str, str]]:
    """``(objective-like key, report field, label with units)`` of every metric shown.

    Args:
        problem: The prepared problem (output name, rocking, 3-D figures).
    """
    out = problem.output
    where = f"{out} in-phase" if problem.rocking else out
    rows = [
        ("peak", METRICS["peak"], f"peak |{out}/ground| [m/m]"),
        ("rms", METRICS["rms"], f"RMS {where} displacement [m]"),
        ("acc", METRICS["acc"], f"RMS {where} acceleration [m/s^2]"),
        ("wk", METRICS["wk"], f"W_k-weighted RMS {where} accel. [m/s^2]"),
    ]
    if problem.has_tool3d:
        rows.append(("rms3d", METRICS["rms3d"], "3-D RMS tool travelling [m]"))
        rows.append(("acc3d", "rms_3d_acceleration_m_s2", "3-D RMS tool accel. travelling [m/s^2]"))
    sag = "static sag m g/sum k [m]" if problem.rocking else "static sag m g/k [m]"
    rows.append(("sag", "static_sag_m", sag))
    return rows


def worsened(
    problem: IsolatorProblem, before: DesignReport, after: DesignReport
) -> list[tuple[str, float, float]]:
    """Metrics ``after`` makes worse than ``before`` by more than :data:`WORSE_RATIO`.

    A metric whose ``before`` value is zero or missing (the sag of rigid wheels) is not
    compared.

    Args:
        problem: The prepared problem.
        before: The reference (current isolator or rigid wheels).
        after: The design judged.

    Returns:
        ``(label, before, after)`` of each worsened metric.
    """
    out = []
    for _, field, label in metric_rows(problem):
        b, a = getattr(before, field), getattr(after, field)
        if b is None or a is None or not (math.isfinite(b) and b > 0):
            continue
        if a > b * (1.0 + WORSE_RATIO):
            out.append((label, float(b), float(a)))
    return out


def worsened_warning(objective: str, before_label: str, items) -> str | None:
    """One warning line naming every worsened metric, or None.

    Args:
        objective: The objective the design minimised.
        before_label: What it is compared with (``current``, ``rigid wheels``).
        items: The output of :func:`worsened`.
    """
    if not items:
        return None
    parts = [
        f"{label.rsplit(' [', 1)[0]} +{100 * (a / b - 1):.0f} % ({b:.3g} -> {a:.3g})"
        for label, b, a in items
    ]
    return (
        f"the recommended isolator (objective {objective}) is worse than {before_label} by "
        f"more than {100 * WORSE_RATIO:.0f} % in: " + "; ".join(parts)
    )


_BOUND_TEXT = {
    "max_sag": "the sag limit binds: static sag {sag:.4g} m = max_sag {max_sag:g} m "
    "(k = m g / max_sag); a softer isolator would do better if more sag were allowed",
    "k_min": "the stiffness is at its lower bound k_min {k_min:g} N/m",
    "k_max": "the stiffness is at its upper bound k_max {k_max:g} N/m",
    "damping_ratio_min": "the damping ratio is at its lower bound zeta_min {zeta_min:g}",
    "damping_ratio_max": "the damping ratio is at its upper bound zeta_max {zeta_max:g}"
    "{critical}: the objective asks for more damping than allowed",
}


def bound_notes(active: tuple[str, ...], bounds, sag: float) -> list[str]:
    """One plain sentence per active bound.

    Args:
        active: Names of the active constraints.
        bounds: The :class:`~platvib.apps.isolation.SearchBounds`.
        sag: The design's static sag [m].
    """
    values = dataclasses.asdict(bounds)
    critical = " (critical damping)" if bounds.zeta_max == 1.0 else ""
    return [_BOUND_TEXT[name].format(sag=sag, critical=critical, **values) for name in active]


# --------------------------------------------------------------------------- the table


def _fmt(value, spec: str = ".4g") -> str:
    return "-" if value is None else format(value, spec)


def _each(report, key: str, n: int):
    """A per-mount value of the 'current' column: the mean (the model's mounts may differ)."""
    value = getattr(report, key)
    return None if value is None else value / n


def _table_rows(design) -> list[tuple[str, object, object]]:
    p = design.problem
    b, a = design.before, design.after
    rows = [
        ("stiffness [N/m]", b.stiffness, a.stiffness),
        ("damping [N s/m]", b.damping, a.damping),
        ("damping ratio", b.damping_ratio, a.damping_ratio),
        ("isolator frequency [Hz]", b.isolator_frequency_hz, a.isolator_frequency_hz),
        ("first arm frequency [Hz]", b.first_arm_frequency_hz, a.first_arm_frequency_hz),
    ]
    for key, field, label in metric_rows(p):
        rows.append((label, getattr(b, field), getattr(a, field)))
        if key == "peak":
            rows.append(("  at [Hz]", b.peak_frequency_hz, a.peak_frequency_hz))
    if p.rocking and p.mount_mode == "symmetric":
        n = p.mount_count
        rows[2:2] = [
            ("per mount (mean) stiffness [N/m]", _each(b, "stiffness", n), a.stiffness / n),
            ("per mount (mean) damping [N s/m]", _each(b, "damping", n), a.damping / n),
        ]
    if p.has_tool3d:
        rows[-3:-3] = [
            ("RMS ee_x travelling [m]", b.rms_ee_x_m, a.rms_ee_x_m),
            ("RMS ee_y travelling [m]", b.rms_ee_y_m, a.rms_ee_y_m),
            ("RMS ee_z travelling [m]", b.rms_ee_z_m, a.rms_ee_z_m),
        ]
    return rows


def _header(design) -> list[str]:
    p = design.problem
    f = p.frequency_hz
    logs = f.size > 2 and np.allclose(np.diff(np.log(f)), np.log(f[1] / f[0]))
    lines = [
        f"isolator design for {p.spec.name}: objective {design.objective}, worst case over "
        f"{p.n_configurations} configuration(s), input {p.input_name}",
        f"true peak over {f[0]:g}-{f[-1]:g} Hz (refined from {f.size} {'log' if logs else 'linear'}"
        f" points); floor {p.psd.label}, RMS over {p.band_hz[0]:g}-{p.band_hz[1]:g} Hz "
        f"({p.rms_frequency_hz.size} log points, Simpson; half-grid change "
        f"{p.rms_convergence(design.stiffness, design.damping):.1e}); W_k of ISO 2631-1",
        f"sprung mass {p.sprung_mass:.6g} kg; feasible k {design.stiffness_range[0]:.6g}-"
        f"{design.stiffness_range[1]:.6g} N/m; {design.evaluations} evaluations",
    ]
    if p.rocking:
        spread = (
            "one stiffness and one damping each"
            if p.mount_mode == "symmetric"
            else "all scaled together, the model's ratios kept"
        )
        lines.append(f"mounts: {p.mount_count}, {spread}; totals below unless 'per mount'")
    if p.has_tool3d:
        lines.append(
            f"travelling profile at {p.speed:g} m/s, track coherence {p.track_coherence:g}; "
            f"3-D RMS at the worst configuration "
            f"(half-grid change {p.tool3d_convergence(design.stiffness, design.damping):.1e})"
        )
    return lines


def format_table(design, *, warnings: bool = True) -> str:
    """The before/after table of ``platvib isolate``: every metric, the active bounds, the
    band-edge peaks and (``warnings``) the worsened metrics.

    Args:
        design: An :class:`~platvib.apps.isolation.IsolatorDesign`.
        warnings: End with the design's warnings (the command line prints them on stderr).
    """
    b, a = design.before, design.after
    rows = _table_rows(design)
    width = max([32] + [len(label) for label, _, _ in rows])
    lines = _header(design) + [f"{'':{width}} {b.label:>14} {a.label:>14}"]
    lines += [f"{label:{width}} {_fmt(x):>14} {_fmt(y):>14}" for label, x, y in rows]
    lines.append(
        f"objective value {design.value:.6g} "
        f"(worst at configuration {design.worst_configuration!r})"
    )
    active = ", ".join(design.active_constraints) if design.active_constraints else "none"
    lines.append(f"active constraints: {active}")
    lines += [f"  {note}" for note in design.bound_notes]
    for r in (b, a):
        if r.peak_at_band_edge:
            lines.append(
                f"peak of '{r.label}' is the band edge {r.peak_frequency_hz:g} Hz (still "
                "rising there): not a resonance; widen fmin_hz/fmax_hz to see it"
            )
    if warnings:
        lines += [f"warning: {w}" for w in design.warnings]
    return "\n".join(lines)
