"""Bode diagrams: magnitude [dB] and phase [deg] over log frequency, several responses overlaid."""

from __future__ import annotations

from collections.abc import Sequence

from platvib.plot._base import figure, save

__all__ = [
    "bode",
]


def bode(
    responses: Sequence,
    labels: Sequence[str] | None = None,
    *,
    output: str | int = 0,
    path=None,
    title: str | None = None,
):
    """Draw a Bode diagram of one or more frequency responses.

    Args:
        responses: :class:`platvib.analysis.frf.FrequencyResponse` objects.
        labels: Legend label per response.
        output: The output (name or index) of each response to draw.
        path: PNG file to write (the figure is closed), or None to return it open.
        title: Figure title.

    Returns:
        The matplotlib figure.
    """
    fig, axes = figure(2, 1, size=(8.0, 6.5), sharex=True)
    ax_mag, ax_ph = axes[0, 0], axes[1, 0]
    labels = list(labels) if labels is not None else [None] * len(responses)
    units = set()
    for resp, label in zip(responses, labels):
        idx = resp._index(output)
        units.add(resp.units[idx])
        name = f"{resp.input_name} -> {resp.outputs[idx]}"
        ax_mag.semilogx(resp.frequency_hz, resp.magnitude_db(idx), label=label or name)
        ax_ph.semilogx(resp.frequency_hz, resp.phase_deg(idx), label=label or name)
    unit = " / ".join(sorted(units))
    ax_mag.set_ylabel(f"magnitude [dB re 1 {unit}]")
    ax_ph.set_ylabel("phase [deg]")
    ax_ph.set_xlabel("frequency [Hz]")
    for ax in (ax_mag, ax_ph):
        ax.grid(True, which="both", alpha=0.3)
    ax_mag.legend(loc="best", fontsize="small")
    if title:
        ax_mag.set_title(title)
    save(fig, path)
    return fig
