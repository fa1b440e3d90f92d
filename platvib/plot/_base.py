"""Matplotlib set-up shared by the figure modules: a headless backend and saving."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

if not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")

__all__ = [
    "FIGURE_FORMATS",
    "check_figure_path",
    "clear_drawing",
    "figure",
    "margins",
    "offscreen_figure",
    "save",
    "write_figure",
]

#: File suffixes a figure may be written as (raster for screens, vector for papers).
FIGURE_FORMATS = (".png", ".svg", ".pdf")


def figure(rows: int = 1, cols: int = 1, *, size=(8.0, 6.0), sharex: bool = False):
    """A new figure and its axes (a pyplot figure: a notebook shows it)."""
    import matplotlib.pyplot as plt  # here: a figure only written to a file does without

    return plt.subplots(rows, cols, figsize=size, sharex=sharex, squeeze=False)


def offscreen_figure(rows: int = 1, cols: int = 1, *, size=(8.0, 6.0), sharex: bool = False):
    """A figure and its axes for files only: drawn by Agg, never shown by pyplot.

    Not registered with pyplot, so that one can be kept and drawn again (a notebook would
    show every open pyplot figure).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, cols, sharex=sharex, squeeze=False)


def clear_drawing(fig) -> None:
    """Remove the lines and legends of a figure, keep its axes (and their ticks) to draw again.

    A figure drawn again this way saves creating the axes and the tick artists (half of the
    time of a figure of many axes); its next drawing sets the data limits afresh.
    """
    for ax in fig.axes:
        for line in list(ax.lines):
            line.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        ax.ignore_existing_data_limits = True
        ax.set_autoscale_on(True)
    for legend in list(fig.legends):
        legend.remove()


def margins(
    fig,
    *,
    left: float,
    right: float,
    top: float,
    bottom: float,
    wspace: float = 0.0,
    hspace: float = 0.0,
) -> None:
    """Place a figure's grid of axes by margins and gaps in inches (a fixed layout).

    What ``tight_layout`` and ``bbox_inches="tight"`` find by measuring every tick label
    (several layout passes over the figure's text: most of the time of a many-axes
    figure), given once for a figure whose labels are known.

    Args:
        fig: The figure (axes from :func:`figure`).
        left: Margin left of the axes [in].
        right: Margin right of the axes [in].
        top: Margin above the axes [in].
        bottom: Margin below the axes [in].
        wspace: Gap between columns [in].
        hspace: Gap between rows [in].
    """
    width, height = fig.get_size_inches()
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    axes_w = (width - left - right - (cols - 1) * wspace) / cols
    axes_h = (height - top - bottom - (rows - 1) * hspace) / rows
    fig.subplots_adjust(
        left=left / width,
        right=1.0 - right / width,
        top=1.0 - top / height,
        bottom=bottom / height,
        wspace=wspace / axes_w,
        hspace=hspace / axes_h,
    )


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


def write_figure(fig, path: str | os.PathLike, *, tight: bool = True) -> Path:
    """Write a figure (PNG, SVG or PDF by the suffix), creating the directory; keep it open.

    Args:
        fig: The figure.
        path: The file.
        tight: Crop the figure to what it draws (an extra layout pass over every text);
            False for a figure laid out by :func:`margins`.

    Returns:
        The path written.

    Raises:
        ArgumentError: the suffix is not one of :data:`FIGURE_FORMATS`.
    """
    from platvib.fileio import atomic_write

    path = check_figure_path(path)
    suffix = path.suffix.lower()
    # through a temporary renamed once complete: a full disk or Ctrl-C leaves the old file
    with atomic_write(path, "wb") as fh:
        # zlib level 3 (matplotlib's default is 6): the same pixels in half the encoding
        # time, 7 % larger; a hand-written RGB writer (alpha dropped) saved another 12 % of
        # the encoding but under 2 % of a figure's whole write (the drawing is the rest)
        # (the fixed-layout figures, written many at a time; a cropped one keeps level 6)
        png = {"pil_kwargs": {"compress_level": 3}} if suffix == ".png" and not tight else {}
        fig.savefig(fh, format=suffix[1:], dpi=120, bbox_inches="tight" if tight else None, **png)
    return path


def save(fig, path: str | os.PathLike | None, *, tight: bool = True) -> None:
    """Save a figure (:func:`write_figure`) and close it; keep it open if path is None.

    Args:
        fig: The figure.
        path: The file, or None.
        tight: Crop the figure to what it draws (see :func:`write_figure`).
    """
    if path is None:
        return
    import matplotlib.pyplot as plt

    try:
        write_figure(fig, path, tight=tight)
    finally:
        plt.close(fig)
