"""Matplotlib set-up shared by the figure modules: a headless backend and saving."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

if not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["FIGURE_FORMATS", "check_figure_path", "figure", "save"]

#: File suffixes a figure may be written as (raster for screens, vector for papers).
FIGURE_FORMATS = (".png", ".svg", ".pdf")


def figure(rows: int = 1, cols: int = 1, *, size=(8.0, 6.0), sharex: bool = False):
    """A new figure and its axes."""
    return plt.subplots(rows, cols, figsize=size, sharex=sharex, squeeze=False)


def check_figure_path(path: str | os.PathLike) -> Path:
    """The path of a figure file, refused unless it ends in a known format.

    Raises:
        ArgumentError: the suffix is not one of :data:`FIGURE_FORMATS`.
    """
    path = Path(path)
    if path.suffix.lower() not in FIGURE_FORMATS:
        from platvib.errors import ArgumentError

        raise ArgumentError(
            f"a figure file must end in {', '.join(FIGURE_FORMATS[:-1])} or {FIGURE_FORMATS[-1]}",
            file=str(path),
        )
    return path


def save(fig, path: str | os.PathLike | None) -> None:
    """Save a figure (PNG, SVG or PDF by the suffix), creating the directory, and close it.

    Keeps the figure open if path is None.
    """
    if path is None:
        return
    try:
        path = check_figure_path(path)
    except Exception:
        plt.close(fig)
        raise
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
