"""Mode shapes drawn on the bodies: platform, unsprung body, mounts, wheels and arm.

The drawn geometry comes from :func:`platvib.analysis.geometry.scene`: the boxes move
rigidly with their joint frames (a pitch mode tilts the platform, a roll mode rolls it),
the mounts stretch between the bodies, the wheels ride on the body that sits on them. A
mode is drawn as the model moved by ``scale * phi`` (solid, the displacements of the
mass-normalised shape times the scale named in the legend) over the model at rest (grey,
dashed), in three views: side (x-z), front (y-z, where roll shows) and top (x-y, where the
arm's swing about theta1 shows).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence

import numpy as np

from platvib.analysis.geometry import auto_scale, mode_scene
from platvib.plot._base import (
    clear_drawing,
    figure,
    margins,
    offscreen_figure,
    save,
    write_figure,
)

__all__ = [
    "VIEWS",
    "animate_mode",
    "mode_shape_files",
    "mode_shapes",
    "stderr_progress",
]

#: The views: (name, horizontal axis, vertical axis, their labels).
VIEWS = (
    ("side view (x-z)", 0, 2, "x [m]", "z [m]"),
    ("front view (y-z)", 1, 2, "y [m]", "z [m]"),
    ("top view (x-y)", 0, 1, "x [m]", "y [m]"),
)


def _platform_label(sc) -> str:
    box = sc.box("platform")
    if box.schematic:
        return "platform (schematic size)"
    lx, ly, lz = 2.0 * box.half
    return f"platform {lx:.3g} x {ly:.3g} x {lz:.3g} m"


def _joined(parts, h: int, v: int) -> tuple[np.ndarray, np.ndarray]:
    """Several polylines as one, NaN between them (one artist draws them all)."""
    gap = np.full((1, 3), np.nan)
    pts = np.vstack([row for part in parts for row in (np.asarray(part), gap)])
    return pts[:, h], pts[:, v]


def _scene_lines(sc, h: int, v: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The drawn lines of one view of a scene: ``(part, x, y)`` each, in drawing order.

    One line per box, one for all the mounts, one for all the wheels, the arm and the tool:
    the same parts, in the same order, for every displacement of the same model (an
    animation moves them by replacing their data).

    Args:
        sc: The scene (:class:`~platvib.analysis.geometry.Scene`).
        h: Index of the horizontal axis (0 x, 1 y).
        v: Index of the vertical axis (1 y, 2 z).
    """
    out = [(box.name, box.edges()[:, h], box.edges()[:, v]) for box in sc.boxes]
    if len(sc.mounts):
        out.append(("mounts", *_joined(sc.mounts, h, v)))
    if len(sc.wheels):
        out.append(("wheels", *_joined(sc.wheels, h, v)))
    out.append(("arm", sc.arm[:, h], sc.arm[:, v]))
    out.append(("tool", np.array([sc.tool[h]]), np.array([sc.tool[v]])))
    return out


def _part_style(part: str, sc, labels: bool) -> dict:
    """Line width, markers and legend label of a drawn part."""
    names = {
        "platform": _platform_label(sc) if labels else None,
        "unsprung": "unsprung body (schematic)",
        "mounts": "isolator mounts",
        "wheels": "wheels",
        "tool": "tool",
    }
    label = names.get(part) if labels else None
    if part == "arm":
        return dict(marker="o", ms=4, lw=2.0)
    if part == "tool":
        return dict(marker="*", ms=11, ls="none", label=label)
    return dict(lw={"platform": 1.2, "unsprung": 0.9}.get(part, 0.8), label=label)


def _draw_scene(ax, sc, h: int, v: int, *, style: str, color, labels: bool, alpha=1.0) -> list:
    """One view of a :class:`~platvib.analysis.geometry.Scene` (axes ``h`` and ``v``).

    Args:
        ax: Matplotlib axes.
        sc: The scene.
        h: Index of the horizontal axis (0 x, 1 y).
        v: Index of the vertical axis (1 y, 2 z).
        style: Line style.
        color: Line colour.
        labels: Give the parts legend labels (the moved drawing does).
        alpha: Opacity.

    Returns:
        The lines drawn, in the order of :func:`_scene_lines`.
    """
    lines = []
    for part, x, y in _scene_lines(sc, h, v):
        kw = dict(color=color, ls=style, alpha=alpha) | _part_style(part, sc, labels)
        lines += ax.plot(x, y, **kw)
    return lines


def _view_axes(ax, view, h, v, xlabel, ylabel, title: str) -> None:
    if v == 2:
        ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{title}, {view}", fontsize="small", y=1.0)  # y: no title placement pass


def _scale_handle(scale: float):
    from matplotlib.lines import Line2D

    return Line2D(
        [], [], color="C3", lw=2.0, marker="o", ms=4, label=f"displacements x {scale:.3g}"
    )


def _legend(fig, ax) -> None:
    """The parts' legend under the figure: at rest, platform (its size), mounts, wheels, tool."""
    from matplotlib.lines import Line2D

    handles, _ = ax.get_legend_handles_labels()
    rest = Line2D([], [], color="0.6", ls="--", label="at rest")
    fig.legend(
        handles=[rest] + handles,
        loc="lower center",
        ncol=min(len(handles) + 1, 7),
        fontsize="small",
        frameon=False,
    )


def _mode_indices(modes, indices: Sequence[int] | None) -> list[int]:
    """The modes to draw, 0-based, checked (default the first four)."""
    from platvib.errors import ArgumentError

    n = modes.linear.n
    indices = list(range(min(4, n))) if indices is None else list(indices)
    bad = [i + 1 for i in indices if not 0 <= i < n]
    if bad or not indices:
        raise ArgumentError(f"modes are 1 to {n}, got {bad or 'none'}", field="--modes")
    return indices


def _grid_figure(count: int, *, offscreen: bool = False):
    """The figure of ``count`` modes: three rows of views per row of up to four modes."""
    rows, cols = _grid_figure_size(count)
    make = offscreen_figure if offscreen else figure
    fig, axes = make(rows, cols, size=(4.4 * cols, 3.9 * rows))
    # fixed margins [in]: tick labels and axis labels left, two title lines on top, the
    # parts' legend under the last row (tight_layout took two thirds of the figure's time)
    margins(fig, left=0.7, right=0.15, top=0.9, bottom=0.85, wspace=0.75, hspace=0.75)
    return fig, axes


def _draw_modes(fig, axes, modes, indices: list[int], scale, title: str | None) -> None:
    """Draw the modes ``indices`` into the axes of :func:`_grid_figure`."""
    from platvib.analysis.modes import dominant_dofs

    lin = modes.linear
    cols, nv = axes.shape[1], len(VIEWS)
    freq = modes.natural_frequencies_hz
    dom = dominant_dofs(modes)
    for k, idx in enumerate(indices):
        s = scale if scale is not None else auto_scale(modes, idx)
        rest, moved = mode_scene(modes, idx, 0.0), mode_scene(modes, idx, s)
        head = f"mode {idx + 1}: {freq[idx]:.2f} Hz ({lin.free_names[dom[idx]]})"
        for row, (view, h, v, xlabel, ylabel) in enumerate(VIEWS):
            ax = axes[nv * (k // cols) + row, k % cols]
            _draw_scene(ax, rest, h, v, style="--", color="0.6", labels=False)
            _draw_scene(ax, moved, h, v, style="-", color="C3", labels=row == 0)
            ax.set_aspect("equal", adjustable="datalim")
            _view_axes(ax, view, h, v, xlabel, ylabel, head)
            if row == 0:  # the scale of this mode, explained
                ax.legend(handles=[_scale_handle(s)], loc="upper right", fontsize="x-small")
    _legend(fig, axes[0, 0])
    for k in range(axes.size // nv):
        for row in range(nv):
            axes[nv * (k // cols) + row, k % cols].set_visible(k < len(indices))
    fig.suptitle(
        (title or f"{lin.spec.name} ({lin.variant}): mode shapes")
        + "\n(displacements: the mass-normalised shape times the scale in the legend)",
        fontsize="medium",
        y=1.0 - 0.1 / fig.get_size_inches()[1],  # 0.1 in from the top, in the top margin
        va="top",
    )


def mode_shapes(
    modes,
    indices: Sequence[int] | None = None,
    *,
    scale: float | None = None,
    path=None,
    title: str | None = None,
):
    """Mode shapes on the bodies: per mode a side (x-z), a front (y-z) and a top view (x-y).

    Args:
        modes: :class:`platvib.analysis.modes.Modes`.
        indices: Modes to draw, 0-based (default the first four); any modes, any order.
        scale: Multiplier of the mass-normalised shapes (default: per mode, the largest
            motion is 15 % of the drawing's size); the legend names it.
        path: Figure file (.png, .svg, .pdf), or None to return the figure open.
        title: Figure title.

    Returns:
        The matplotlib figure.
    """
    indices = _mode_indices(modes, indices)
    fig, axes = _grid_figure(len(indices))
    _draw_modes(fig, axes, modes, indices, scale, title)
    save(fig, path, tight=_too_narrow(axes))
    return fig


def mode_shape_files(jobs: Sequence[tuple], *, indices: Sequence[int] | None = None) -> list:
    """Several :func:`mode_shapes` figures written to files, drawn on one reused figure.

    A new figure's axes, and the tick labels of its first drawing, are about half of the
    time of a figure of twelve views: the figures after the first reuse them.

    Args:
        jobs: ``(modes, path, title)`` per figure (a figure file: .png, .svg, .pdf).
        indices: Modes of every figure, 0-based (default the first four of each).

    Returns:
        The paths written.
    """
    fig = axes = None
    written = []
    for modes, path, title in jobs:
        chosen = _mode_indices(modes, indices)
        if axes is None or _grid_figure_size(len(chosen)) != axes.shape:
            fig, axes = _grid_figure(len(chosen), offscreen=True)
        else:
            clear_drawing(fig)
        _draw_modes(fig, axes, modes, chosen, None, title)
        written.append(write_figure(fig, path, tight=_too_narrow(axes)))
    return written


def _too_narrow(axes) -> bool:
    """One or two columns of views are narrower than the title and the parts' legend: the
    file then grows to them (``bbox_inches="tight"``, a layout pass more)."""
    return axes.shape[1] < 3


def _grid_figure_size(count: int) -> tuple[int, int]:
    """Rows and columns of axes of :func:`_grid_figure` for ``count`` modes."""
    cols = min(count, 4)
    return len(VIEWS) * -(-count // cols), cols


def stderr_progress(what: str, *, after_s: float = 2.0, every_s: float = 2.0) -> Callable:
    """A ``progress(done, total)`` callback: a line on stderr once a job has run ``after_s``.

    Args:
        what: What is being done (``"modes --gif"``).
        after_s: Silent before this [s].
        every_s: At most one line per this interval [s].
    """
    start = time.monotonic()
    last = [start - every_s]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if now - start < after_s or (now - last[0] < every_s and done < total):
            return
        last[0] = now
        sys.stderr.write(f"{what}: {done}/{total} frames, {now - start:.0f} s\n")
        sys.stderr.flush()

    return progress


def animate_mode(
    modes,
    index: int = 0,
    path=None,
    *,
    scale: float | None = None,
    frames: int = 24,
    fps: int = 12,
    progress: Callable[[int, int], None] | None = None,
):
    """An animated GIF of one mode (one period, ``frames`` frames), three views.

    Args:
        modes: :class:`platvib.analysis.modes.Modes`.
        index: The mode, 0-based.
        path: GIF file to write (None: return the animation unsaved).
        scale: Multiplier of the mass-normalised shape (default automatic).
        frames: Frames per period.
        fps: Frames per second of the GIF.
        progress: Called as ``progress(frames_done, frames)`` while the GIF is written.

    Returns:
        With ``path`` None, the ``matplotlib.animation.FuncAnimation`` (to show or save);
        otherwise the path of the GIF written.
    """
    from pathlib import Path

    lin = modes.linear
    s = scale if scale is not None else auto_scale(modes, index)
    rest = mode_scene(modes, index, 0.0)
    shapes = [mode_scene(modes, index, s * np.cos(2 * np.pi * k / frames)) for k in range(frames)]
    allpts = np.vstack([rest.points()] + [sc.points() for sc in shapes])
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    pad = 0.15 * max(float((hi - lo).max()), 0.3)
    make = figure if path is None else offscreen_figure  # a file only: no pyplot figure
    fig, axes = make(1, len(VIEWS), size=(5.0 * len(VIEWS), 5.0))
    freq = modes.natural_frequencies_hz[index]
    fig.suptitle(
        f"{lin.spec.name} ({lin.variant}) mode {index + 1}: {freq:.2f} Hz, "
        f"displacements x {s:.3g} (mass-normalised shape)"
    )
    moving = []  # per view, the moved drawing's lines: a frame replaces their data
    for ax, (view, h, v, xlabel, ylabel) in zip(axes[0], VIEWS):
        _draw_scene(ax, rest, h, v, style="--", color="0.6", labels=False)
        side = h == 0 and v == 2  # the parts' legend comes from the side view
        moving.append(_draw_scene(ax, shapes[0], h, v, style="-", color="C3", labels=side))
        ax.set_xlim(lo[h] - pad, hi[h] + pad)
        ax.set_ylim(min(lo[v], 0.0) - pad, hi[v] + pad)
        ax.set_aspect("equal", adjustable="box")
        _view_axes(ax, view, h, v, xlabel, ylabel, f"mode {index + 1}")
    _legend(fig, axes[0, 0])
    fig.subplots_adjust(bottom=0.16)  # the parts' legend under the views' x labels
    scale_legend = axes[0, 0].legend(
        handles=[_scale_handle(s)], loc="upper right", fontsize="x-small"
    )

    def draw(k: int) -> list:
        for (_, h, v, _, _), lines in zip(VIEWS, moving):
            for line, (_, x, y) in zip(lines, _scene_lines(shapes[k], h, v)):
                line.set_data(x, y)
        return [line for lines in moving for line in lines] + [scale_legend]

    if path is None:
        from matplotlib.animation import FuncAnimation

        return FuncAnimation(fig, draw, frames=frames, blit=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_gif(fig, draw, frames, fps, path, progress=progress)
    return path


def _write_gif(fig, draw, frames: int, fps: int, path, *, progress=None, dpi: int = 80) -> None:
    """The frames as a GIF, the still part (axes, text, the model at rest) rendered once.

    Each frame restores that background and draws only the artists ``draw(k)`` returns
    (the moved lines and, above them, the legend they pass under): what
    ``FuncAnimation.save`` with ``PillowWriter`` writes, without laying out every tick
    label again for every frame (most of the time of each frame).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    animated = draw(0)
    for artist in animated:
        artist.set_animated(True)  # left out of the background
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in range(frames):
        canvas.restore_region(background)
        for artist in draw(k):
            fig.draw_artist(artist)
        rgba = np.asarray(canvas.buffer_rgba())
        images.append(Image.fromarray(rgba[..., :3].copy(), "RGB"))
        if progress is not None:
            progress(k + 1, frames)
    from platvib.fileio import atomic_write

    with atomic_write(path, "wb") as fh:  # a temporary renamed once complete
        images[0].save(
            fh,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=int(1000 / fps),
            loop=0,
        )
