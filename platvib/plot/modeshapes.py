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
from platvib.plot._base import figure, save

__all__ = ["VIEWS", "animate_mode", "draw_scene", "mode_shapes", "stderr_progress"]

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


def draw_scene(ax, sc, h: int, v: int, *, style: str, color, labels: bool, alpha=1.0) -> None:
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
    """
    kw = dict(color=color, ls=style, alpha=alpha)
    for box in sc.boxes:
        e = box.edges()
        label = None
        if labels:
            label = _platform_label(sc) if box.name == "platform" else "unsprung body (schematic)"
        ax.plot(e[:, h], e[:, v], lw=1.2 if box.name == "platform" else 0.9, label=label, **kw)
    for k, spring in enumerate(sc.mounts):
        label = "isolator mounts" if labels and k == 0 else None
        ax.plot(spring[:, h], spring[:, v], lw=0.8, label=label, **kw)
    for k, disc in enumerate(sc.wheels):
        label = "wheels" if labels and k == 0 else None
        ax.plot(disc[:, h], disc[:, v], lw=0.8, label=label, **kw)
    ax.plot(sc.arm[:, h], sc.arm[:, v], marker="o", ms=4, lw=2.0, **kw)
    ax.plot(
        sc.tool[h],
        sc.tool[v],
        marker="*",
        ms=11,
        ls="none",
        color=color,
        alpha=alpha,
        label="tool" if labels else None,
    )


def _view_axes(ax, view, h, v, xlabel, ylabel, title: str) -> None:
    if v == 2:
        ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{title}, {view}", fontsize="small")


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
    from platvib.analysis.modes import dominant_dofs
    from platvib.errors import ArgumentError

    lin = modes.linear
    if indices is None:
        indices = list(range(min(4, lin.n)))
    bad = [i + 1 for i in indices if not 0 <= i < lin.n]
    if bad or not indices:
        raise ArgumentError(f"modes are 1 to {lin.n}, got {bad or 'none'}", field="--modes")
    cols = min(len(indices), 4)
    rows = -(-len(indices) // cols)
    nv = len(VIEWS)
    fig, axes = figure(nv * rows, cols, size=(4.4 * cols, 3.9 * nv * rows))
    freq = modes.natural_frequencies_hz
    dom = dominant_dofs(modes)
    for k, idx in enumerate(indices):
        s = scale if scale is not None else auto_scale(modes, idx)
        rest, moved = mode_scene(modes, idx, 0.0), mode_scene(modes, idx, s)
        head = f"mode {idx + 1}: {freq[idx]:.2f} Hz ({lin.free_names[dom[idx]]})"
        for row, (view, h, v, xlabel, ylabel) in enumerate(VIEWS):
            ax = axes[nv * (k // cols) + row, k % cols]
            draw_scene(ax, rest, h, v, style="--", color="0.6", labels=False)
            draw_scene(ax, moved, h, v, style="-", color="C3", labels=row == 0)
            ax.set_aspect("equal", adjustable="datalim")
            _view_axes(ax, view, h, v, xlabel, ylabel, head)
            if row == 0:  # the scale of this mode, explained
                ax.legend(handles=[_scale_handle(s)], loc="upper right", fontsize="x-small")
    _legend(fig, axes[0, 0])
    for k in range(len(indices), rows * cols):
        for row in range(nv):
            axes[nv * (k // cols) + row, k % cols].set_visible(False)
    fig.suptitle(
        (title or f"{lin.spec.name} ({lin.variant}): mode shapes")
        + "\n(displacements: the mass-normalised shape times the scale in the legend)",
        fontsize="medium",
    )
    fig.tight_layout(rect=(0.0, 0.03, 1.0, 1.0))
    save(fig, path)
    return fig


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
    """An animated GIF of one mode (one period, ``frames`` frames) with PillowWriter.

    Args:
        modes: :class:`platvib.analysis.modes.Modes`.
        index: The mode, 0-based.
        path: GIF file to write (None: return the animation unsaved).
        scale: Multiplier of the mass-normalised shape (default automatic).
        frames: Frames per period.
        fps: Frames per second of the GIF.
        progress: Called as ``progress(frames_done, frames)`` while the GIF is written.

    Returns:
        The ``matplotlib.animation.FuncAnimation``.
    """
    from pathlib import Path

    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    lin = modes.linear
    s = scale if scale is not None else auto_scale(modes, index)
    rest = mode_scene(modes, index, 0.0)
    shapes = [mode_scene(modes, index, s * np.cos(2 * np.pi * k / frames)) for k in range(frames)]
    allpts = np.vstack([rest.points()] + [sc.points() for sc in shapes])
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    pad = 0.15 * max(float((hi - lo).max()), 0.3)
    fig, axes = figure(1, len(VIEWS), size=(5.0 * len(VIEWS), 5.0))
    freq = modes.natural_frequencies_hz[index]
    fig.suptitle(
        f"{lin.spec.name} ({lin.variant}) mode {index + 1}: {freq:.2f} Hz, "
        f"displacements x {s:.3g} (mass-normalised shape)"
    )

    def draw(k):
        for ax, (view, h, v, xlabel, ylabel) in zip(axes[0], VIEWS):
            ax.clear()
            draw_scene(ax, rest, h, v, style="--", color="0.6", labels=False)
            draw_scene(ax, shapes[k], h, v, style="-", color="C3", labels=h == 0 and v == 2)
            ax.set_xlim(lo[h] - pad, hi[h] + pad)
            ax.set_ylim(min(lo[v], 0.0) - pad, hi[v] + pad)
            ax.set_aspect("equal", adjustable="box")
            _view_axes(ax, view, h, v, xlabel, ylabel, f"mode {index + 1}")
            if h == 0 and v == 2:
                ax.legend(handles=[_scale_handle(s)], loc="upper right", fontsize="x-small")
        if not fig.legends:
            _legend(fig, axes[0, 0])
        return []

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        anim.save(
            str(path),
            writer=PillowWriter(fps=fps),
            dpi=80,
            progress_callback=(lambda i, n: progress(i + 1, n)) if progress else None,
        )
        plt.close(fig)
    return anim
