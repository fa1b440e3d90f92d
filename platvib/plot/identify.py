"""Figures of model updating: measured vs model modes per pose, parameter confidence
intervals, and a designed experiment against random pose sets."""

from __future__ import annotations

import numpy as np

from platvib.plot._base import figure, save

__all__ = ["plot_design", "plot_fit"]


def plot_fit(result, truth: dict | None = None, *, path=None, sigma: float = 3.0):
    """Measured vs model frequencies before and after the update, and the parameters.

    Args:
        result: :class:`platvib.apps.identify.fit.FitResult`.
        truth: Optional true values by parameter name (a simulated experiment).
        path: PNG file to write (the figure is closed), or None to return it open.
        sigma: Width of the confidence intervals in standard deviations.

    Returns:
        The matplotlib figure.
    """
    fig, axes = figure(3, 1, size=(9.0, 10.0))
    d = result.data
    x = d.pose + 0.08 * (d.mode - (d.mode.max() + 1) / 2)
    ax = axes[0][0]
    ax.errorbar(x, d.frequency_hz, yerr=d.frequency_std(), fmt="ko", ms=4, label="measured")
    ax.plot(x, result.before_hz, "x", color="tab:red", label="model before")
    ax.plot(x, result.after_hz, "+", color="tab:blue", ms=9, label="model after")
    ax.set_yscale("log")
    ax.set_ylabel("natural frequency [Hz]")
    ax.set_xticks(range(len(d.poses)), [str(i + 1) for i in range(len(d.poses))])
    ax.set_xlabel("pose")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, which="both", alpha=0.3)

    ax = axes[1][0]
    std = d.frequency_std()
    ax.axhspan(-1.0, 1.0, color="0.85", label="+-1 std of the measurement")
    ax.plot(x, (result.before_hz - d.frequency_hz) / std, "x", color="tab:red", label="before")
    ax.plot(x, (result.after_hz - d.frequency_hz) / std, "+", color="tab:blue", ms=9,
            label="after")  # fmt: skip
    ax.set_yscale("symlog", linthresh=3.0)
    ax.set_ylabel("(model - measured) / std_hz")
    ax.set_xticks(range(len(d.poses)), [str(i + 1) for i in range(len(d.poses))])
    ax.set_xlabel("pose")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)

    _intervals(axes[2][0], result, truth, sigma)
    fig.tight_layout()
    save(fig, path)
    return fig


def _intervals(ax, result, truth, sigma: float) -> None:
    """Fitted / model value - 1 with its +-sigma interval; not identifiable in grey."""
    names = result.names
    pos = np.arange(len(names))
    init = result.initial
    rel = 100 * (result.values / init - 1)
    err = 100 * sigma * result.std / init
    for i, ok in enumerate(result.identifiable):
        color = "tab:blue" if ok else "0.6"
        e = err[i] if np.isfinite(err[i]) else 0.0
        ax.errorbar(pos[i], rel[i], yerr=e, fmt="o", color=color, capsize=4)
        if not ok:
            ax.annotate("not identifiable", (pos[i], rel[i]), fontsize=7, color="0.4",
                        xytext=(4, 4), textcoords="offset points")  # fmt: skip
    if truth:
        t = [100 * (truth[n] / v - 1) if n in truth else np.nan for n, v in zip(names, init)]
        ax.plot(pos, t, "r_", ms=18, mew=2, label="truth")
        ax.legend(loc="best", fontsize=8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(pos, names, rotation=30, ha="right", fontsize=8)
    lim = np.nanmax(np.abs(np.concatenate([rel[result.identifiable], [5.0]])))
    ax.set_ylim(-2.5 * lim, 2.5 * lim)
    ax.set_ylabel(f"fitted / model - 1 [%] (+-{sigma:g} std)")
    ax.grid(True, alpha=0.3)


def plot_design(result, *, path=None):
    """The designed poses' D-criterion against random pose sets, and the expected stds.

    Args:
        result: :class:`platvib.apps.identify.design.DesignResult`.
        path: PNG file to write (the figure is closed), or None to return it open.

    Returns:
        The matplotlib figure.
    """
    fig, axes = figure(1, 2, size=(11.0, 4.2))
    ax = axes[0][0]
    finite = result.random_d[np.isfinite(result.random_d)]
    if finite.size:
        ax.hist(finite, bins=30, color="0.7", label=f"{len(result.random_d)} random sets")
    ax.axvline(result.random_median_d, color="k", ls="--", label="random median")
    ax.axvline(result.d_criterion, color="tab:blue", lw=2, label="designed")
    ax.set_xlabel("D-criterion: log det Fisher information")
    ax.set_ylabel("count")
    ax.legend(loc="best", fontsize=8)
    ax = axes[0][1]
    names = [p.name for p in result.params]
    ax.bar(range(len(names)), 100 * result.expected_rel_std, color="tab:blue")
    ax.set_yscale("log")
    ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("expected std [% of the value]")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    save(fig, path)
    return fig
