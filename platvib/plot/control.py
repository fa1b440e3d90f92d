"""Active isolation figures: closed-loop transmissibility and the Pareto front."""

from __future__ import annotations

import numpy as np

from platvib.plot._base import figure, save

__all__ = ["control_transmissibility", "pareto_front"]


def control_transmissibility(result, path=None, *, title: str | None = None):
    """``|ee_z / ground|`` of the closed loop beside the best passive isolator's.

    Args:
        result: :class:`platvib.apps.control.WorkspaceResult` (its first configuration).
        path: PNG file to write (the figure is closed), or None to return it open.
        title: Figure title (default: controller, schedule and worst-case figures).

    Returns:
        The matplotlib figure.
    """
    fig, axes = figure(1, 1, size=(8.0, 5.0))
    ax = axes[0, 0]
    freq = result.frequency_hz
    pd = result.passive_design
    ax.loglog(
        freq,
        np.abs(result.transmissibility_passive),
        color="C0",
        label=f"best passive (k {pd['stiffness']:.3g} N/m, zeta {pd['damping_ratio']:.2f})",
    )
    ax.loglog(freq, np.abs(result.transmissibility), color="C1", label=result.settings.controller)
    lo, hi = result.settings.band_hz
    ax.axvspan(lo, hi, color="0.92", zorder=0, label=f"statistics band {lo:g}-{hi:g} Hz")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|ee_z / ground| [m/m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    worst, passive = result.worst(), result.passive_worst()
    if title is None:
        ratio = passive.tool_rms_m / worst.tool_rms_m if worst else float("nan")
        title = (
            f"{result.settings.controller} (schedule {result.settings.schedule}) at "
            f"{result.names[0]}: worst-case tool RMS {ratio:.3g} x below passive over "
            f"{len(result.names)} configurations"
        )
    ax.set_title(title, fontsize=10)
    save(fig, path)
    return fig


def pareto_front(front, path=None, *, title: str | None = None):
    """Tool RMS against RMS actuator force over the LQG force weight.

    Args:
        front: :class:`platvib.apps.control.ParetoFront`.
        path: PNG file to write, or None to return the figure open.
        title: Figure title.

    Returns:
        The matplotlib figure.
    """
    fig, axes = figure(1, 1, size=(7.0, 5.0))
    ax = axes[0, 0]
    ax.plot(front.force_rms_n, 1e3 * front.tool_rms_m, "o-", color="C1", label="LQG")
    for r, f, t in zip(front.weight, front.force_rms_n, front.tool_rms_m):
        ax.annotate(
            f"R={r:.2g}", (f, 1e3 * t), fontsize=7, xytext=(3, 3), textcoords="offset points"
        )
    ax.axhline(1e3 * front.passive_tool_rms_m, color="C0", ls="--", label="passive (no force)")
    ax.set_xlabel("RMS actuator force [N]")
    ax.set_ylabel("tool RMS displacement [mm]")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(title or "Pareto front: tool RMS against actuator force", fontsize=10)
    save(fig, path)
    return fig
