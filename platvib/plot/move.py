"""Time histories of a platform move: the commanded acceleration and the tool's deviation."""

from __future__ import annotations

import numpy as np

from platvib.plot._base import figure, save

__all__ = ["move_history"]


def move_history(
    histories: dict,
    *,
    path=None,
    title: str | None = None,
    tolerance_m=None,
    input_label: str = "platform acc. [m/s^2]",
):
    """The platform acceleration and the tool's deviation of one or more moves.

    Args:
        histories: ``label -> (time_s, acceleration, deviation (3 x len(time_s)) [m],
            move_time_s)``.
        path: Figure file to write, or None to return the figure open.
        title: Figure title.
        tolerance_m: Settle tolerance drawn as a band [m], or None.
        input_label: Label of the input's axis.
    """
    fig, axes = figure(4, 1, size=(8.0, 8.5), sharex=True)
    names = ("ee_x", "ee_y", "ee_z")
    for i, (label, (t, acc, dev, t_end)) in enumerate(histories.items()):
        color = f"C{i}"
        axes[0, 0].plot(t, acc, color=color, lw=0.9, label=label)
        for k in range(3):
            axes[k + 1, 0].plot(t, np.asarray(dev[k]) * 1e3, color=color, lw=0.8, label=label)
        for ax in axes[:, 0]:
            ax.axvline(t_end, color=color, lw=0.6, ls=":")
    axes[0, 0].set_ylabel(input_label)
    for k, name in enumerate(names):
        ax = axes[k + 1, 0]
        ax.set_ylabel(f"{name} deviation [mm]")
        if tolerance_m is not None:
            ax.axhspan(-tolerance_m * 1e3, tolerance_m * 1e3, color="0.85", zorder=0)
    axes[-1, 0].set_xlabel("time [s] (dotted: end of each move)")
    for ax in axes[:, 0]:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    axes[0, 0].set_title(title or "platform move: the tool relative to the platform")
    fig.tight_layout()
    save(fig, path)
    return fig
