"""Mode shapes on a stick figure of the platform and arm, and an animated GIF of a mode.

The stick figure joins the joint frames of the chain (ground, unsprung mass, platform,
arm joints, tool) in the ground frame; the platform and the unsprung mass are drawn as
boxes. A mode is drawn as the configuration moved by ``scale * phi`` (solid) over the
configuration at rest (grey, dashed).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from platvib.plot._base import figure, save


def _points(modes, index: int, amount: float):
    from platvib.simulate import chain_points

    lin = modes.linear
    return chain_points(lin, amount * modes.shapes[:, index])


def _auto_scale(modes, index: int) -> float:
    """Scale of the shape so that the largest point moves by 15 % of the figure's size."""
    names, rest = _points(modes, index, 0.0)
    _, moved = _points(modes, index, 1e-4)
    size = max(float(np.ptp(rest, axis=0).max()), 0.3)
    motion = float(np.abs(moved - rest).max()) / 1e-4
    return 0.15 * size / motion if motion > 0 else 1.0


def _box(ax, centre, size, **kw) -> None:
    """A box outline (x-z side view) of half sizes ``size`` around ``centre``."""
    cx, cz = centre[0], centre[2]
    hx, hz = size
    ax.plot(
        [cx - hx, cx + hx, cx + hx, cx - hx, cx - hx],
        [cz - hz, cz - hz, cz + hz, cz + hz, cz - hz],
        **kw,
    )


def _reach(names, pts) -> float:
    """Size of the arm at rest [m]: sets the drawn size of the platform boxes."""
    plat = list(names).index("z_s")
    return max(float(np.ptp(pts[plat:], axis=0).max()), 0.3)


def _draw(ax, names, pts, reach: float, *, style: str, color, label: str | None, alpha=1.0) -> None:
    """Side view (x horizontal, z vertical): unsprung and platform boxes, arm, tool (star)."""
    plat = list(names).index("z_s")
    # platform box, unsprung box, ground
    _box(ax, pts[plat], (0.35 * reach, 0.06 * reach), color=color, ls=style, alpha=alpha, lw=1.2)
    if "z_u" in names:
        iu = list(names).index("z_u")
        _box(ax, pts[iu], (0.3 * reach, 0.03 * reach), color=color, ls=style, alpha=alpha, lw=1.0)
        ax.plot(
            [pts[iu][0], pts[plat][0]],
            [pts[iu][2], pts[plat][2]],
            color=color,
            ls=":",
            alpha=alpha,
        )
    arm = pts[plat:]
    ax.plot(
        arm[:, 0],
        arm[:, 2],
        ls=style,
        marker="o",
        ms=4,
        color=color,
        alpha=alpha,
        lw=2.0,
        label=label,
    )
    ax.plot(arm[-1, 0], arm[-1, 2], marker="*", ms=10, color=color, alpha=alpha, ls="none")


def mode_shapes(
    modes,
    indices: Sequence[int] | None = None,
    *,
    scale: float | None = None,
    path=None,
    title: str | None = None,
):
    """Mode shapes on stick figures (side view x-z), one panel per mode.

    Args:
        modes: :class:`platvib.modes.Modes`.
        indices: Modes to draw, 0-based (default the first four).
        scale: Multiplier of the mass-normalised shapes (default: the largest motion is
            15 % of the figure's size).
        path: PNG file to write, or None to return the figure open.
        title: Figure title.

    Returns:
        The matplotlib figure.
    """
    lin = modes.linear
    if indices is None:
        indices = list(range(min(4, lin.n)))
    cols = min(len(indices), 4)
    rows = -(-len(indices) // cols)
    fig, axes = figure(rows, cols, size=(4.2 * cols, 4.2 * rows))
    freq = modes.natural_frequencies_hz
    from platvib.modes import dominant_dofs

    dom = dominant_dofs(modes)
    for k, idx in enumerate(indices):
        ax = axes[k // cols, k % cols]
        s = scale if scale is not None else _auto_scale(modes, idx)
        names, rest = _points(modes, idx, 0.0)
        _, moved = _points(modes, idx, s)
        reach = _reach(names, rest)
        _draw(ax, names, rest, reach, style="--", color="0.6", label="at rest")
        _draw(ax, names, moved, reach, style="-", color="C3", label=f"mode x {s:.3g}")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"mode {idx + 1}: {freq[idx]:.2f} Hz ({lin.free_names[dom[idx]]})")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small")
    for k in range(len(indices), rows * cols):
        axes[k // cols, k % cols].set_visible(False)
    fig.suptitle(title or f"{lin.spec.name} ({lin.variant}): mode shapes, side view")
    fig.tight_layout()
    save(fig, path)
    return fig


def animate_mode(
    modes,
    index: int = 0,
    path=None,
    *,
    scale: float | None = None,
    frames: int = 24,
    fps: int = 12,
):
    """An animated GIF of one mode (one period, ``frames`` frames) with PillowWriter.

    Args:
        modes: :class:`platvib.modes.Modes`.
        index: The mode, 0-based.
        path: GIF file to write (None: return the animation unsaved).
        scale: Multiplier of the mass-normalised shape (default automatic).
        frames: Frames per period.
        fps: Frames per second of the GIF.

    Returns:
        The ``matplotlib.animation.FuncAnimation``.
    """
    from pathlib import Path

    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    lin = modes.linear
    s = scale if scale is not None else _auto_scale(modes, index)
    names, rest = _points(modes, index, 0.0)
    shapes = [_points(modes, index, s * np.cos(2 * np.pi * k / frames))[1] for k in range(frames)]
    allpts = np.vstack([rest] + shapes)
    reach = _reach(names, rest)
    fig, axes = figure(1, 1, size=(5.5, 5.0))
    ax = axes[0, 0]
    freq = modes.natural_frequencies_hz[index]

    def draw(k):
        ax.clear()
        _draw(ax, names, rest, reach, style="--", color="0.6", label="at rest")
        _draw(ax, names, shapes[k], reach, style="-", color="C3", label=f"mode x {s:.3g}")
        ax.axhline(0.0, color="k", lw=0.6)
        pad = 0.45 * max(float(np.ptp(allpts, axis=0).max()), 0.3)
        ax.set_xlim(allpts[:, 0].min() - pad, allpts[:, 0].max() + pad)
        ax.set_ylim(min(allpts[:, 2].min(), 0.0) - 0.2 * pad, allpts[:, 2].max() + 0.2 * pad)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="x-small")
        ax.set_title(f"{lin.spec.name} ({lin.variant}) mode {index + 1}: {freq:.2f} Hz")
        return []

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        anim.save(str(path), writer=PillowWriter(fps=fps), dpi=80)
        plt.close(fig)
    return anim
