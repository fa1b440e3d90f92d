"""Convergence of the stiffness observer: estimates over time with 3-sigma bands."""

from __future__ import annotations

import numpy as np

from platvib.plot._base import figure, save

__all__ = [
    "convergence",
]

_PANELS = (
    ("stiffness", "stiffness k [N/m]"),
    ("damping", "damping b [N s/m]"),
    ("mass", "mass m [kg]"),
    ("natural_frequency_hz", "natural frequency [Hz]"),
)


def convergence(
    result,
    truth=None,
    *,
    path=None,
    title: str | None = None,
    sigma: float = 3.0,
    reference_label: str = "truth",
):
    """Draw k, b, m and f_n over time, each with its ``sigma`` band.

    With a truth the panels show the error against it in % (band included), else the values.

    Args:
        result: :class:`platvib.apps.estimation.EstimationResult`.
        truth: Optional true values: a dict by quantity name, or a
            :class:`~platvib.apps.estimation.SyntheticData` (time-varying stiffness drawn as such).
        path: PNG file to write (the figure is closed), or None to return it open.
        title: Figure title.
        sigma: Width of the band in standard deviations.
        reference_label: Legend label of ``truth`` (e.g. ``"1-DOF fit"`` when it is a fit).

    Returns:
        The matplotlib figure.
    """
    fig, axes = figure(len(_PANELS), 1, size=(8.0, 9.0), sharex=True)
    t = result.time
    tail = slice(3 * t.size // 4, None)
    for ax, (name, label) in zip(axes[:, 0], _PANELS):
        v = np.asarray(result.values[name])
        s = np.asarray(result.std[name])
        ref = _reference(truth, name, t.size)
        if ref is not None and not np.all(ref != 0):  # a zero truth (an undamped demo)
            ref = None  # has no relative error: the estimate itself is drawn
        if ref is None:  # the estimate itself with its band
            ax.fill_between(
                t,
                v - sigma * s,
                v + sigma * s,
                color="C0",
                alpha=0.3,
                lw=0,
                label=f"±{sigma:g} σ",
            )
            ax.plot(t, v, color="C0", lw=1.0, label="estimate")
            lo = np.nanmin((v - sigma * s)[tail])
            hi = np.nanmax((v + sigma * s)[tail])
            span = max(hi - lo, 1e-9 * abs(v[-1]) if np.isfinite(v[-1]) else 1.0, 1e-300)
            if np.isfinite(lo) and np.isfinite(hi):
                ax.set_ylim(lo - 2 * span, hi + 2 * span)
            ax.set_ylabel(label)
        else:  # error against the truth, in %, with the band
            e = 100 * (v / ref - 1)
            b = 100 * sigma * s / np.abs(ref)
            ax.fill_between(t, e - b, e + b, color="C0", alpha=0.3, lw=0, label=f"±{sigma:g} σ")
            ax.plot(t, e, color="C0", lw=1.0, label=f"estimate − {reference_label}")
            ax.axhline(0.0, color="k", ls="--", lw=1.0, label=reference_label)
            lim = np.nanmax((np.abs(e) + b)[tail])
            if np.isfinite(lim) and lim > 0:
                ax.set_ylim(-3 * lim, 3 * lim)
            ax.set_ylabel(f"{label.split(' [')[0]} error [%]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(title or "stiffness observer: convergence")
    save(fig, path)
    return fig


def _reference(truth, name: str, n: int):
    """The true values of a quantity at every sample, or None."""
    if truth is None:
        return None
    if hasattr(truth, "truth"):  # SyntheticData: stiffness may change over time
        series = {
            "stiffness": truth.stiffness,
            "natural_frequency_hz": truth.natural_frequency_hz,
        }.get(name)
        return np.asarray(series) if series is not None else np.full(n, truth.truth()[name])
    if name in truth:
        return np.full(n, float(truth[name]))
    return None
