"""Figures of modal analysis: the stabilisation diagram over the FRF sum, and measured
against synthesised FRFs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from platvib.plot._base import check_figure_path, offscreen_figure, write_figure

__all__ = ["plot_modal"]


def plot_modal(result, path, channels=None) -> Path:
    """Write the stabilisation diagram (poles per order, chosen clusters coloured, the
    identified modes as vertical lines) above the FRF sum or output spectrum, and, for an
    input-output result, the measured against the synthesised FRFs.

    Args:
        result: A :class:`platvib.apps.modal.core.ModalResult`.
        path: The figure file (.png, .svg or .pdf).
        channels: Output names for the legend.

    Returns:
        The path written.
    """
    path = check_figure_path(path)
    io = result.frf is not None and result.synthesised is not None
    fig, axes = offscreen_figure(3 if io else 2, 1, size=(9.0, 10.0 if io else 7.0), sharex=True)
    d = result.diagram
    ax = axes[0][0]
    f = d.frequency_hz
    ax.plot(f[~d.stable], d.orders[~d.stable], ".", color="0.75", ms=3, label="unstable")
    st = d.stable & (d.chosen < 0)
    ax.plot(f[st], d.orders[st], "+", color="0.35", ms=4, label="stable, not a mode")
    ch = d.chosen >= 0
    ax.scatter(f[ch], d.orders[ch], c=d.chosen[ch], cmap="tab10", s=12, label="chosen cluster")
    for m in result.modes:
        for a in axes[:, 0]:
            a.axvline(m.frequency_hz, color="tab:red", lw=0.6, alpha=0.6)
    ax.set_ylabel("model order")
    ax.set_title(f"stabilisation diagram ({result.method}): {len(result.modes)} modes")
    ax.legend(loc="upper right", fontsize=7)
    lo, hi = result.band_hz
    ax = axes[1][0]
    if io:
        fr = result.frf
        sel = (fr.frequency_hz >= lo) & (fr.frequency_hz <= hi)
        s = np.linalg.svd(fr.H[sel], compute_uv=False)
        ax.semilogy(
            fr.frequency_hz[sel], np.abs(fr.H[sel]).sum(axis=(1, 2)), "k", lw=1, label="FRF sum"
        )
        ax.semilogy(
            fr.frequency_hz[sel], s[:, 0], color="tab:blue", lw=0.8, label="first singular value"
        )
        ax.set_ylabel("|H|")
        ax.legend(fontsize=7)
        ax = axes[2][0]
        names = channels or [f"out {o + 1}" for o in range(fr.H.shape[1])]
        for o in range(fr.H.shape[1]):
            (line,) = ax.semilogy(
                fr.frequency_hz[sel], np.abs(fr.H[sel, o, 0]), lw=1, label=f"{names[o]} measured"
            )
            ax.semilogy(
                fr.frequency_hz[sel],
                np.abs(result.synthesised[sel, o, 0]),
                "--",
                color=line.get_color(),
                lw=1,
                label=f"{names[o]} synthesised",
            )
        ax.set_ylabel("|H| (input 1)")
        ax.legend(fontsize=6, ncol=2)
    else:
        ax.text(0.5, 0.5, "output only: no FRF", transform=ax.transAxes, ha="center")
    axes[-1][0].set_xlabel("frequency [Hz]")
    axes[0][0].set_xlim(lo, hi)
    return write_figure(fig, path)


def html_figures(result, channels) -> list:
    """Plotly figures for the HTML report: the stabilisation diagram and the mode shapes.

    Args:
        result: A :class:`platvib.apps.modal.core.ModalResult`.
        channels: Output names, in the order of the shapes.

    Returns:
        ``plotly.graph_objects.Figure`` objects.
    """
    import plotly.graph_objects as go

    d = result.diagram
    f = d.frequency_hz
    stab = go.Figure()
    for mask, name, style in (
        (~d.stable, "unstable", {"color": "#bbbbbb", "size": 3}),
        (d.stable & (d.chosen < 0), "stable, not a mode", {"color": "#555555", "size": 4}),
        (d.chosen >= 0, "chosen", {"color": d.chosen[d.chosen >= 0], "size": 6}),
    ):
        stab.add_trace(
            go.Scatter(x=f[mask], y=d.orders[mask], mode="markers", name=name, marker=style)
        )
    for m in result.modes:
        stab.add_vline(x=m.frequency_hz, line_width=1, line_color="red", opacity=0.5)
    stab.update_layout(
        title=f"stabilisation diagram ({result.method})",
        xaxis_title="frequency [Hz]",
        yaxis_title="model order",
    )
    shapes = go.Figure()
    for k, m in enumerate(result.modes):
        # a real-valued picture: magnitude signed by the phase's half plane
        sign = np.where(np.cos(np.angle(m.shape)) >= 0, 1.0, -1.0)
        shapes.add_trace(
            go.Bar(
                x=list(channels),
                y=sign * np.abs(m.shape),
                name=f"mode {k + 1}: {m.frequency_hz:.4g} Hz, MPC {m.mpc:.2f}",
            )
        )
    shapes.update_layout(
        title="mode shapes at the outputs (largest entry 1)",
        barmode="group",
        yaxis_title="shape [-]",
    )
    return [stab, shapes]
