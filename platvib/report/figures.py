"""Plotly figures of the HTML report: Bode diagrams, 3-D mode animations, heat maps.

Bode diagrams show the value under the cursor (frequency [Hz], magnitude [dB] and the
linear value with its unit, phase [deg]) and toggle variants (click a legend entry, or the
buttons above the plot). A mode animation draws :func:`platvib.analysis.geometry.scene`
(the same geometry as the matplotlib figures) over one period, with a mode selector.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Curve", "bode_figure", "heatmap_figure", "mode_animation"]

_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf")


@dataclass(frozen=True)
class Curve:
    """One response drawn in a Bode diagram.

    Attributes:
        label: Legend label (the variant).
        frequency_hz: Frequencies [Hz].
        response: Complex response.
        units: Unit of the response (``m/m``, ``rad/m``).
        markers: Frequency [Hz] and magnitude of points to mark (peaks), with a label each.
        dash: Line dash (``"solid"``, ``"dash"``, ``"dot"``) or None.
        mode: ``"lines"``, or ``"markers"`` for measured / simulated points.
    """

    label: str
    frequency_hz: np.ndarray
    response: np.ndarray
    units: str
    markers: tuple[tuple[float, float, str], ...] = ()
    dash: str | None = None
    mode: str = "lines"


def bode_figure(curves: Sequence[Curve], *, title: str, output: str):
    """A Bode diagram (magnitude [dB] over phase [deg], log frequency) with hover and toggles.

    Args:
        curves: The responses (one legend group each: hiding one hides both panels).
        title: Figure title.
        output: Output name (the axis label).

    Returns:
        A ``plotly.graph_objects.Figure``.
    """
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.06)
    per_curve = []
    for k, c in enumerate(curves):
        first = len(fig.data)
        _bode_traces(fig, c, _COLORS[k % len(_COLORS)])
        per_curve.append(range(first, len(fig.data)))
    units = " / ".join(sorted({c.units for c in curves}))
    fig.update_xaxes(type="log", showgrid=True, row=1, col=1)
    fig.update_xaxes(type="log", title_text="frequency [Hz]", showgrid=True, row=2, col=1)
    fig.update_yaxes(title_text=f"|{output}| [dB re 1 {units}]", row=1, col=1)
    fig.update_yaxes(title_text="phase [deg]", row=2, col=1)
    fig.update_layout(
        title=dict(text=title, y=0.98),
        hovermode="x",
        height=660,
        margin=dict(t=110),
        legend=dict(orientation="h", y=-0.12),
    )
    if len(curves) > 1:
        fig.update_layout(updatemenus=[_variant_buttons(curves, per_curve, len(fig.data))])
    return fig


def _bode_traces(fig, c: Curve, color: str) -> None:
    """Magnitude and phase traces of one curve (one legend group), and its peak markers."""
    import plotly.graph_objects as go

    mag = np.abs(c.response)
    with np.errstate(divide="ignore"):
        db = 20.0 * np.log10(mag)
    phase = np.degrees(np.unwrap(np.angle(c.response)))
    hover = (
        f"<b>{c.label}</b><br>%{{x:.5g}} Hz<br>|H| = %{{customdata:.6g}} {c.units}"
        "<br>%{y:.3f} dB<extra></extra>"
    )
    line = dict(color=color, dash=c.dash)
    fig.add_trace(
        go.Scatter(
            x=c.frequency_hz,
            y=db,
            customdata=mag,
            name=c.label,
            legendgroup=c.label,
            line=line,
            mode=c.mode,
            hovertemplate=hover,
        ),
        row=1,
        col=1,
    )
    fig.add_trace(
        go.Scatter(
            x=c.frequency_hz,
            y=phase,
            name=c.label,
            legendgroup=c.label,
            showlegend=False,
            line=line,
            mode=c.mode,
            hovertemplate=f"<b>{c.label}</b><br>%{{x:.5g}} Hz<br>%{{y:.2f}} deg<extra></extra>",
        ),
        row=2,
        col=1,
    )
    if c.markers:
        fm = np.array([m[0] for m in c.markers])
        mm = np.array([m[1] for m in c.markers])
        fig.add_trace(
            go.Scatter(
                x=fm,
                y=20.0 * np.log10(mm),
                customdata=mm,
                text=[m[2] for m in c.markers],
                mode="markers",
                marker=dict(symbol="x", size=9, color=color),
                name=f"{c.label}: peaks",
                legendgroup=c.label,
                showlegend=False,
                hovertemplate=f"<b>%{{text}}</b><br>%{{x:.6g}} Hz<br>|H| = %{{customdata:.6g}}"
                f" {c.units}<extra></extra>",
            ),
            row=1,
            col=1,
        )


def _variant_buttons(curves, per_curve, n_traces: int) -> dict:
    """Buttons: every variant, or one alone."""
    buttons = [dict(label="all", method="restyle", args=[{"visible": [True] * n_traces}])]
    for c, idx in zip(curves, per_curve):
        vis = [i in idx for i in range(n_traces)]
        buttons.append(dict(label=f"only {c.label}", method="restyle", args=[{"visible": vis}]))
    return dict(
        type="buttons",
        direction="right",
        x=0.0,
        y=1.08,
        xanchor="left",
        yanchor="bottom",
        buttons=buttons,
    )


# --------------------------------------------------------------------------- modes in 3-D


def _parts(sc) -> list[np.ndarray]:
    """Polylines of a scene (NaN breaks): boxes, mounts, wheels, arm, tool."""
    gap = np.full((1, 3), np.nan)

    def join(lines):
        if not lines:
            return np.full((1, 3), np.nan)
        return np.vstack([np.vstack([ln, gap]) for ln in lines])

    return [
        join([b.edges() for b in sc.boxes]),
        join(list(sc.mounts)),
        join(list(sc.wheels)),
        sc.arm,
        sc.tool[None, :],
    ]


_PART_STYLE = (
    ("bodies", dict(mode="lines", line=dict(width=4))),
    ("mounts", dict(mode="lines", line=dict(width=2))),
    ("wheels", dict(mode="lines", line=dict(width=3))),
    ("arm", dict(mode="lines+markers", line=dict(width=7), marker=dict(size=4))),
    ("tool", dict(mode="markers", marker=dict(size=7, symbol="diamond"))),
)


def mode_animation(modes, indices: Sequence[int], *, frames: int = 24, title: str):
    """A 3-D animation of modes over one period, a button per mode to choose which.

    Args:
        modes: :class:`platvib.analysis.modes.Modes`.
        indices: The modes, 0-based.
        frames: Frames per period.
        title: Figure title.

    Returns:
        A ``plotly.graph_objects.Figure`` with frames (play / pause, a slider).
    """
    import plotly.graph_objects as go

    from platvib.analysis.geometry import auto_scale, mode_scene
    from platvib.analysis.modes import dominant_dofs

    lin = modes.linear
    freq = modes.natural_frequencies_hz
    dom = dominant_dofs(modes)
    fig = go.Figure()
    rest = _parts(mode_scene(modes, indices[0], 0.0))
    for k, ((name, style), pts) in enumerate(zip(_PART_STYLE, rest)):
        trace = _scatter3d(pts, f"at rest: {name}", "#999999", style, True, dash=True)
        trace.update(legendgroup="rest", showlegend=k == 0, name="at rest" if k == 0 else name)
        fig.add_trace(trace)
    scales = {i: auto_scale(modes, i) for i in indices}
    scenes = {
        i: [mode_scene(modes, i, scales[i] * np.cos(2 * np.pi * k / frames)) for k in range(frames)]
        for i in indices
    }
    moving = []
    for m, i in enumerate(indices):
        color = _COLORS[1] if m == 0 else _COLORS[m % len(_COLORS)]
        for (name, style), pts in zip(_PART_STYLE, _parts(scenes[i][0])):
            moving.append(len(fig.data))
            trace = _scatter3d(pts, f"mode {i + 1}: {name}", color, style, m == 0)
            legend = {"arm": f"mode {i + 1}: displacements x {scales[i]:.3g}", "tool": "tool"}
            trace.update(legendgroup=f"mode{i}", showlegend=name in legend)
            if name in legend:
                trace.update(name=legend[name])
            fig.add_trace(trace)
    fig.frames = [
        go.Frame(
            name=str(k),
            data=[
                go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2])
                for i in indices
                for p in _parts(scenes[i][k])
            ],
            traces=moving,
        )
        for k in range(frames)
    ]
    n_rest, n_part = len(_PART_STYLE), len(_PART_STYLE)
    buttons = []
    for m, i in enumerate(indices):
        vis = [True] * n_rest + [mm == m for mm in range(len(indices)) for _ in range(n_part)]
        label = f"mode {i + 1}: {freq[i]:.3g} Hz ({lin.free_names[dom[i]]})"
        buttons.append(dict(label=label, method="restyle", args=[{"visible": vis}]))
    pts = np.vstack([np.vstack(_parts(s)) for i in indices for s in scenes[i]])
    fig.update_layout(_scene_layout(pts, title, buttons, frames))
    return fig


def _scene_layout(pts: np.ndarray, title: str, buttons: list, frames: int) -> dict:
    """Layout of a mode animation: equal axes around every drawn point, the controls."""
    lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
    pad = 0.1 * float(np.max(hi - lo))
    return dict(
        title=title,
        height=640,
        scene=dict(
            aspectmode="data",
            xaxis=dict(title="x [m]", range=[lo[0] - pad, hi[0] + pad]),
            yaxis=dict(title="y [m]", range=[lo[1] - pad, hi[1] + pad]),
            zaxis=dict(title="z [m]", range=[min(lo[2], 0.0) - pad, hi[2] + pad]),
        ),
        legend=dict(x=1.0, y=0.95, xanchor="left"),
        margin=dict(r=220),
        updatemenus=[
            dict(type="dropdown", x=0.0, y=1.08, xanchor="left", buttons=buttons),
            _play_buttons(),
        ],
        sliders=[_slider(frames)],
    )


def _scatter3d(pts, name, color, style, visible, dash=False):
    import plotly.graph_objects as go

    kw = {k: dict(v) for k, v in style.items() if isinstance(v, dict)}
    kw.update({k: v for k, v in style.items() if not isinstance(v, dict)})
    if "line" in kw:
        kw["line"]["color"] = color
        if dash:
            kw["line"]["dash"] = "dash"
            kw["line"]["width"] = max(1, kw["line"]["width"] // 2)
    if "marker" in kw:
        kw["marker"]["color"] = color
    return go.Scatter3d(
        x=pts[:, 0],
        y=pts[:, 1],
        z=pts[:, 2],
        name=name,
        visible=visible,
        hovertemplate="x %{x:.4f} m<br>y %{y:.4f} m<br>z %{z:.4f} m<extra>" + name + "</extra>",
        **kw,
    )


def _play_buttons() -> dict:
    play = dict(frame=dict(duration=60, redraw=True), fromcurrent=True, mode="immediate")
    return dict(
        type="buttons",
        direction="right",
        x=0.55,
        y=1.08,
        xanchor="left",
        buttons=[
            dict(
                label="play", method="animate", args=[None, dict(play, transition={"duration": 0})]
            ),
            dict(
                label="pause",
                method="animate",
                args=[[None], dict(frame=dict(duration=0, redraw=False), mode="immediate")],
            ),
        ],
    )


def _slider(frames: int) -> dict:
    steps = [
        dict(
            label=f"{k}/{frames}",
            method="animate",
            args=[[str(k)], dict(frame=dict(duration=0, redraw=True), mode="immediate")],
        )
        for k in range(frames)
    ]
    return dict(steps=steps, x=0.05, len=0.9, currentvalue=dict(prefix="phase step "))


# --------------------------------------------------------------------------- maps


def heatmap_figure(x, y, z, *, x_label: str, y_label: str, value_label: str, title: str):
    """A heat map with the value under the cursor.

    Args:
        x: Column coordinates.
        y: Row coordinates.
        z: Values, shape ``(len(y), len(x))``.
        x_label: x axis label with unit.
        y_label: y axis label with unit.
        value_label: The value's name with unit.
        title: Figure title.
    """
    import plotly.graph_objects as go

    fig = go.Figure(
        go.Heatmap(
            x=np.asarray(x),
            y=np.asarray(y),
            z=np.asarray(z, dtype=float),
            colorbar=dict(title=value_label),
            hovertemplate=f"{x_label} %{{x:.4g}}<br>{y_label} %{{y:.4g}}<br>{value_label} "
            "%{z:.6g}<extra></extra>",
        )
    )
    fig.update_layout(title=title, xaxis_title=x_label, yaxis_title=y_label, height=600)
    return fig
