"""Matplotlib set-up shared by the figure modules: a headless backend and saving."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

if not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402


def figure(rows: int = 1, cols: int = 1, *, size=(8.0, 6.0), sharex: bool = False):
    """A new figure and its axes."""
    return plt.subplots(rows, cols, figsize=size, sharex=sharex, squeeze=False)


def save(fig, path: str | os.PathLike | None) -> None:
    """Save a figure as PNG (creating the directory) and close it; keep it open if path is None."""
    if path is None:
        return
    path = Path(path)
    if path.suffix.lower() != ".png":
        from platvib.errors import ArgumentError

        plt.close(fig)
        raise ArgumentError("a figure file must end in .png", file=str(path))
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
