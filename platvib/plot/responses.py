"""Bode diagrams that show the truth: magnitude [dB] and phase [deg] over log frequency.

A response with a model behind it (every :func:`platvib.analysis.frf.frf`) is drawn on its
drawing grid (:meth:`platvib.analysis.frf.FrequencyResponse.drawing`: log-spaced, densified
around every damped mode in the band, through the true peak), so the drawn maximum is the
peak the text reports, not a sample 2 dB below it. The natural frequencies inside the band
are marked, the true peak (or "rising at the band's edge") is marked and labelled, and the
title says which configuration it is.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from platvib.plot._base import (
    clear_drawing,
    figure,
    margins,
    offscreen_figure,
    save,
    write_figure,
)

__all__ = ["bode", "bode_files", "pose_text", "transmissibility_plot"]


def pose_text(lin) -> str:
    """``"default pose"`` or ``"q = (0.1, -1, ...) rad"`` for a linear model's configuration.

    Args:
        lin: A :class:`platvib.analysis.linear.LinearModel`.
    """
    spec = lin.spec
    q = tuple(float(lin.q[name]) for name in spec.joint_names)
    try:
        default = tuple(float(v) for v in spec.configuration())
    except Exception:  # a model without configurations: all zeros is its default
        default = (0.0,) * len(q)
    if np.allclose(q, default, rtol=0, atol=1e-12):
        return "default pose"
    return "q = (" + ", ".join(f"{v:.4g}" for v in q) + ")"


#: Size of a Bode diagram [in].
_BODE_SIZE = (8.0, 6.5)


def bode(
    responses: Sequence,
    labels: Sequence[str] | None = None,
    *,
    output: str | int = 0,
    path=None,
    title: str | None = None,
    pose: str | None = None,
    dense: bool = True,
):
    """Draw a Bode diagram of one or more frequency responses.

    Args:
        responses: :class:`platvib.analysis.frf.FrequencyResponse` objects.
        labels: Legend label per response.
        output: The output (name or index) of each response to draw.
        path: Figure file to write (the figure is closed), or None to return it open.
        title: Figure title (the configuration is added on a second line).
        pose: The configuration's description (default: from the first response's model,
            :func:`pose_text`).
        dense: Draw each response on its drawing grid (True), or on its own grid only.

    Returns:
        The matplotlib figure.
    """
    fig, axes = figure(2, 1, size=_BODE_SIZE, sharex=True)
    _draw_bode(fig, axes, responses, labels, output, title, pose, dense)
    save(fig, path, tight=False)
    return fig


def bode_files(
    responses: Sequence,
    labels: Sequence[str] | None,
    jobs: Sequence[tuple],
    *,
    pose: str | None = None,
    dense: bool = True,
) -> list:
    """:func:`bode` diagrams of several outputs of the same responses, written to files.

    One figure is drawn again for each (a new figure's axes and log-axis ticks are about a
    third of a Bode diagram's time); the files are those :func:`bode` writes.

    Args:
        responses: :class:`platvib.analysis.frf.FrequencyResponse` objects.
        labels: Legend label per response.
        jobs: ``(output, path, title)`` per figure (a figure file: .png, .svg, .pdf).
        pose: The configuration's description (default: :func:`pose_text`).
        dense: Draw each response on its drawing grid (True), or on its own grid only.

    Returns:
        The paths written.
    """
    fig, axes = offscreen_figure(2, 1, size=_BODE_SIZE, sharex=True)
    written = []
    for k, (output, path, title) in enumerate(jobs):
        if k:
            clear_drawing(fig)
        _draw_bode(fig, axes, responses, labels, output, title, pose, dense)
        written.append(write_figure(fig, path, tight=False))
    return written


def _draw_bode(fig, axes, responses, labels, output, title, pose, dense) -> None:
    """Draw :func:`bode`'s diagram into the two axes (magnitude over phase) of ``fig``."""
    ax_mag, ax_ph = axes[0, 0], axes[1, 0]
    labels = list(labels) if labels is not None else [None] * len(responses)
    units = set()
    for k, (resp, label) in enumerate(zip(responses, labels)):
        color = f"C{k % 10}"
        idx = resp._index(output)
        units.add(resp.units[idx])
        name = f"{resp.input_name} -> {resp.outputs[idx]}"
        drawn = resp.drawing() if dense else resp
        ax_mag.semilogx(
            drawn.frequency_hz, drawn.magnitude_db(idx), color=color, label=label or name
        )
        ax_ph.semilogx(drawn.frequency_hz, drawn.phase_deg(idx), color=color, label=label or name)
        _mark_modes(ax_mag, ax_ph, resp, color)
        if resp.exact is not None:
            peak = resp.peak_info(idx)
            text = "rising at the band's edge" if peak.at_band_edge else "peak"
            ax_mag.plot(
                [peak.frequency_hz], [20.0 * np.log10(peak.magnitude)], "v", color=color, ms=6,
                label=f"{text}: {peak.magnitude:.4g} {resp.units[idx]} at "
                f"{peak.frequency_hz:.4g} Hz",
            )  # fmt: skip
    unit = " / ".join(sorted(units))
    ax_mag.set_ylabel(f"magnitude [dB re 1 {unit}]")
    ax_ph.set_ylabel("phase [deg]")
    ax_ph.set_xlabel("frequency [Hz] (dotted: natural frequencies)")
    for ax in (ax_mag, ax_ph):
        ax.grid(True, which="both", alpha=0.3)
    _plain_decades(ax_ph)
    ax_mag.legend(loc="best", fontsize="small")
    if pose is None:
        lin = next((r.linear for r in responses if getattr(r, "linear", None) is not None), None)
        pose = pose_text(lin) if lin is not None else None
    heading = "\n".join(t for t in (title, pose) if t)
    ax_mag.set_title(heading, y=1.0)  # y given: no title placement pass over the ticks
    # fixed margins [in] (what bbox_inches="tight" measured, at a third of the figure's time)
    lines = heading.count("\n") + 1 if heading else 0
    margins(fig, left=0.9, right=0.2, top=0.2 + 0.24 * lines, bottom=0.55, hspace=0.45)


def _plain_decades(ax) -> None:
    """A log frequency axis labelled 1, 10, 100 (and 2, 5, 20 on a narrow band), not
    10^0, 10^1, 10^2: the same ticks as matplotlib's default, without typesetting TeX."""
    from matplotlib.ticker import LogFormatter

    ax.xaxis.set_major_formatter(LogFormatter(10.0))
    ax.xaxis.set_minor_formatter(LogFormatter(10.0, labelOnlyBase=False))


def _mark_modes(ax_mag, ax_ph, resp, color: str) -> None:
    """Dotted vertical lines at the model's natural frequencies inside the band."""
    lo, hi = float(resp.frequency_hz.min()), float(resp.frequency_hz.max())
    for f_n in resp.natural_frequencies_hz:
        if lo <= f_n <= hi:
            for ax in (ax_mag, ax_ph):
                ax.axvline(f_n, color=color, ls=":", lw=0.9, alpha=0.6)


def transmissibility_plot(
    frequency_hz: np.ndarray,
    magnitude: np.ndarray,
    *,
    label: str,
    unit: str,
    peak=None,
    natural_hz: Sequence[float] = (),
    path=None,
    title: str | None = None,
):
    """A magnitude-only response over log frequency (e.g. a power transmissibility).

    Args:
        frequency_hz: Frequencies [Hz] (a drawing grid: densified around the modes).
        magnitude: |H| at them.
        label: Legend label.
        unit: Unit of |H|.
        peak: The true :class:`platvib.analysis.peaks.Peak`, marked if given.
        natural_hz: Natural frequencies to mark [Hz].
        path: Figure file to write (the figure is closed), or None to return it open.
        title: Figure title.

    Returns:
        The matplotlib figure.
    """
    fig, axes = figure(1, 1, size=(8.0, 4.5))
    ax = axes[0, 0]
    with np.errstate(divide="ignore"):
        ax.semilogx(frequency_hz, 20.0 * np.log10(magnitude), color="C0", label=label)
    lo, hi = float(np.min(frequency_hz)), float(np.max(frequency_hz))
    for f_n in natural_hz:
        if lo <= f_n <= hi:
            ax.axvline(f_n, color="C0", ls=":", lw=0.9, alpha=0.6)
    if peak is not None:
        text = "rising at the band's edge" if peak.at_band_edge else "peak"
        ax.plot(
            [peak.frequency_hz], [20.0 * np.log10(peak.magnitude)], "v", color="C0",
            label=f"{text}: {peak.magnitude:.4g} {unit} at {peak.frequency_hz:.4g} Hz",
        )  # fmt: skip
    ax.set_ylabel(f"magnitude [dB re 1 {unit}]")
    ax.set_xlabel("frequency [Hz] (dotted: natural frequencies)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    if title:
        ax.set_title(title)
    save(fig, path)
    return fig
