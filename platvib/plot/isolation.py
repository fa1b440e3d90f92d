"""Isolator design figures: the Bode overlay (rigid / current / recommended) and the trade-off."""

from __future__ import annotations

import numpy as np

from platvib.apps.isolation import METRICS
from platvib.plot._base import figure, save

__all__ = ["isolation_bode", "isolation_tradeoff"]


def isolation_bode(design, *, path=None, title: str | None = None):
    """Tool transmissibility at the worst configuration: rigid wheels, current, recommended.

    Args:
        design: A :class:`platvib.apps.isolation.IsolatorDesign`.
        path: PNG file to write (the figure is closed), or None to return it open.
        title: Figure title (default names the model, configuration and output).

    Returns:
        The matplotlib figure.
    """
    rigid, current, recommended = design.responses()
    p = design.problem
    fig, axes = figure(2, 1, size=(8.0, 6.5), sharex=True)
    ax_mag, ax_ph = axes[0, 0], axes[1, 0]
    curves = [(rigid, "rigid wheels (input z_s)", "0.45", "--")]
    if current is not None:
        b = design.before
        curves.append(
            (
                current,
                f"current isolator: k {b.stiffness:.4g} N/m, zeta {b.damping_ratio:.3g}",
                "tab:blue",
                "-",
            )
        )
    a = design.after
    curves.append(
        (
            recommended,
            f"recommended: k {a.stiffness:.4g} N/m, zeta {a.damping_ratio:.3g}",
            "tab:red",
            "-",
        )
    )
    for resp, label, color, style in curves:
        ax_mag.semilogx(resp.frequency_hz, resp.magnitude_db(0), style, color=color, label=label)
        ax_ph.semilogx(resp.frequency_hz, resp.phase_deg(0), style, color=color, label=label)
        _mark_peak(ax_mag, resp, color)
    ax_mag.axhline(0.0, color="k", lw=0.6, alpha=0.5)
    ax_mag.set_ylabel(f"|{p.output} / ground| [dB re 1 m/m]")
    ax_ph.set_ylabel("phase [deg]")
    ax_ph.set_xlabel("frequency [Hz]")
    for ax in (ax_mag, ax_ph):
        ax.grid(True, which="both", alpha=0.3)
    ax_mag.legend(loc="best", fontsize="small")
    ax_mag.set_title(
        title
        or f"{p.spec.name}: ground -> {p.output} at configuration {design.worst_configuration!r}"
    )
    save(fig, path)
    return fig


def _mark_peak(ax, resp, color) -> None:
    """Mark the maximum of a drawn curve: its true peak (the curve's grid holds the peak
    frequency), or the band edge it rises to ("rising at 100 Hz").

    Args:
        ax: The magnitude axes (dB).
        resp: The drawn response.
        color: Its colour.
    """
    mag = resp.magnitude(0)
    i = int(np.argmax(mag))
    f = float(resp.frequency_hz[i])
    edge = i in (0, mag.size - 1)
    text = f"rising at {f:.4g} Hz (band edge)" if edge else f"peak {mag[i]:.3g} at {f:.3g} Hz"
    ax.plot([f], [20.0 * np.log10(mag[i])], "<" if edge else "v", color=color, ms=7,
            label=text)  # fmt: skip


def isolation_tradeoff(design, *, path=None, title: str | None = None):
    """Best objective against static sag over the stiffness range, with the sag limit.

    Args:
        design: A :class:`platvib.apps.isolation.IsolatorDesign` (with a trade-off).
        path: PNG file to write (the figure is closed), or None to return it open.
        title: Figure title.

    Returns:
        The matplotlib figure.
    """
    t = design.tradeoff
    fig, axes = figure(1, 1, size=(8.0, 5.0))
    ax = axes[0, 0]
    sag_mm = 1e3 * np.asarray(t.static_sag_m)
    ax.loglog(sag_mm, t.value, "-", color="0.3", label="best over damping ratio, per stiffness")
    feasible = np.asarray(t.feasible, dtype=bool)
    if feasible.any():
        ax.loglog(
            sag_mm[feasible],
            t.value[feasible],
            "o",
            ms=4,
            color="tab:green",
            label="within sag limit",
        )
    if (~feasible).any():
        ax.loglog(
            sag_mm[~feasible],
            t.value[~feasible],
            "x",
            ms=5,
            color="tab:gray",
            label="sag limit exceeded",
        )
    ax.axvline(
        1e3 * design.bounds.max_sag,
        color="tab:orange",
        ls="--",
        label=f"sag limit {1e3 * design.bounds.max_sag:g} mm",
    )
    ax.loglog(
        [1e3 * design.static_sag_m],
        [design.value],
        "*",
        ms=14,
        color="tab:red",
        label="recommended",
    )
    b = design.before
    if b.stiffness is not None:
        now = getattr(b, METRICS[design.objective])
        ax.loglog([1e3 * b.static_sag_m], [now], "s", ms=8, color="tab:blue", label="current")
    ax.set_xlabel(
        "static sag of the sprung body m g / sum k [mm]"
        if design.problem.rocking
        else "static sag of the isolator m g / k [mm]"
    )
    if design.objective == "peak":
        p = design.problem
        band = f"{p.frequency_hz[0]:g}-{p.frequency_hz[-1]:g} Hz"
        ax.set_ylabel(f"worst true peak |{p.output} / ground| over {band} [m/m]")
    elif design.objective == "rms3d":
        p = design.problem
        ax.set_ylabel(f"worst 3-D RMS tool displacement [m] (travelling, {p.speed:g} m/s)")
    elif design.objective == "acc":
        ax.set_ylabel(f"worst RMS {design.problem.output} acceleration [m/s^2]")
    elif design.objective == "wk":
        ax.set_ylabel(f"worst W_k-weighted RMS {design.problem.output} acceleration [m/s^2]")
    else:
        ax.set_ylabel(f"worst RMS {design.problem.output} displacement [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    ax.set_title(
        title or f"{design.problem.spec.name}: isolator trade-off ({design.objective} objective)"
    )
    save(fig, path)
    return fig
