"""Mode shapes on a stick figure of the platform and arm, and an animated GIF of a mode.

The stick figure joins the joint frames of the chain (ground, unsprung mass, platform,
arm joints, tool) in the ground frame; the platform and the unsprung mass are drawn as
boxes. A mode is drawn as the configuration moved by ``scale * phi`` (solid) over the
configuration at rest (grey, dashed), in two views: the side view (x-z) and the top view
(x-y), so that a mode moving in y (the arm swinging about theta1) is not taken for a
still arm.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from platvib.plot._base import figure, save

__all__ = [
    "animate_mode",
    "mode_shapes",
]


def _points(modes, index: int, amount: float):
    from platvib.analysis.kinematics import chain_points

    lin = modes.linear
    return chain_points(lin, amount * modes.shapes[:, index])


def _auto_scale(modes, index: int) -> float:
    """Scale of the shape so that the largest point moves by 15 % of the figure's size."""
    names, rest = _points(modes, index, 0.0)
    _, moved = _points(modes, index, 1e-4)
    size = max(float(np.ptp(rest, axis=0).max()), 0.3)
    motion = float(np.abs(moved - rest).max()) / 1e-4
    return 0.15 * size / motion if motion > 0 else 1.0


#: The two views: (name, index of the vertical axis of the panel, its label).
_VIEWS = (("side view (x-z)", 2, "z [m]"), ("top view (x-y)", 1, "y [m]"))


def _box(ax, centre, size, v: int = 2, **kw) -> None:
    """A box outline of half sizes ``size`` around ``centre`` in the x-(axis v) view."""
    cx, cz = centre[0], centre[v]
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


def _draw(
    ax, names, pts, reach: float, *, style: str, color, label: str | None, alpha=1.0, v: int = 2
) -> None:
    """One view (x horizontal, z (v=2) or y (v=1) vertical): boxes, arm, tool (star)."""
    plat = list(names).index("z_s")
    top = v == 1  # boxes as footprints in the top view
    # platform box, unsprung box, ground
    size = (0.35 * reach, (0.25 if top else 0.06) * reach)
    _box(ax, pts[plat], size, v, color=color, ls=style, alpha=alpha, lw=1.2)
    if "z_u" in names:
        iu = list(names).index("z_u")
        size = (0.3 * reach, (0.22 if top else 0.03) * reach)
        _box(ax, pts[iu], size, v, color=color, ls=style, alpha=alpha, lw=1.0)
        ax.plot(
            [pts[iu][0], pts[plat][0]],
            [pts[iu][v], pts[plat][v]],
            color=color,
            ls=":",
            alpha=alpha,
        )
    arm = pts[plat:]
    ax.plot(
        arm[:, 0],
        arm[:, v],
        ls=style,
        marker="o",
        ms=4,
        color=color,
        alpha=alpha,
        lw=2.0,
        label=label,
    )
    ax.plot(arm[-1, 0], arm[-1, v], marker="*", ms=10, color=color, alpha=alpha, ls="none")


def mode_shapes(
    modes,
    indices: Sequence[int] | None = None,
    *,
    scale: float | None = None,
    path=None,
    title: str | None = None,
):
    """Mode shapes on stick figures: per mode a side view (x-z) over a top view (x-y).

    Args:
        modes: :class:`platvib.analysis.modes.Modes`.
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
    fig, axes = figure(2 * rows, cols, size=(4.2 * cols, 8.0 * rows))
    freq = modes.natural_frequencies_hz
    from platvib.analysis.modes import dominant_dofs

    dom = dominant_dofs(modes)
    for k, idx in enumerate(indices):
        s = scale if scale is not None else _auto_scale(modes, idx)
        names, rest = _points(modes, idx, 0.0)
        _, moved = _points(modes, idx, s)
        reach = _reach(names, rest)
        for row, (view, v, ylabel) in enumerate(_VIEWS):
            ax = axes[2 * (k // cols) + row, k % cols]
            _draw(ax, names, rest, reach, style="--", color="0.6", label="at rest", v=v)
            _draw(ax, names, moved, reach, style="-", color="C3", label=f"mode x {s:.3g}", v=v)
            if v == 2:
                ax.axhline(0.0, color="k", lw=0.6)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(
                f"mode {idx + 1}: {freq[idx]:.2f} Hz ({lin.free_names[dom[idx]]}), {view}",
                fontsize="small",
            )
            ax.set_xlabel("x [m]")
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize="x-small")
    for k in range(len(indices), rows * cols):
        for row in range(2):
            axes[2 * (k // cols) + row, k % cols].set_visible(False)
    fig.suptitle(title or f"{lin.spec.name} ({lin.variant}): mode shapes, side and top views")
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
        modes: :class:`platvib.analysis.modes.Modes`.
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
    fig, axes = figure(1, 2, size=(10.5, 5.0))
    freq = modes.natural_frequencies_hz[index]
    fig.suptitle(f"{lin.spec.name} ({lin.variant}) mode {index + 1}: {freq:.2f} Hz")
    pad = 0.45 * max(float(np.ptp(allpts, axis=0).max()), 0.3)

    def draw(k):
        for ax, (view, v, ylabel) in zip(axes[0], _VIEWS):
            ax.clear()
            _draw(ax, names, rest, reach, style="--", color="0.6", label="at rest", v=v)
            _draw(ax, names, shapes[k], reach, style="-", color="C3", label=f"mode x {s:.3g}", v=v)
            ax.set_xlim(allpts[:, 0].min() - pad, allpts[:, 0].max() + pad)
            if v == 2:
                ax.axhline(0.0, color="k", lw=0.6)
                ax.set_ylim(
                    min(allpts[:, 2].min(), 0.0) - 0.2 * pad, allpts[:, 2].max() + 0.2 * pad
                )
            else:
                ax.set_ylim(allpts[:, 1].min() - pad, allpts[:, 1].max() + pad)
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlabel("x [m]")
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize="x-small")
            ax.set_title(view)
        return []

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        anim.save(str(path), writer=PillowWriter(fps=fps), dpi=80)
        plt.close(fig)
    return anim
