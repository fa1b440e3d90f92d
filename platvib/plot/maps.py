"""Heat maps of sweep tables: one column over two joints (``platvib map``)."""

from __future__ import annotations

import numpy as np

from platvib.errors import ArgumentError, DataError
from platvib.plot._base import figure, save

__all__ = [
    "column_unit",
    "grid_table",
    "heatmap",
    "sweep_map",
]

#: Units of the sweep columns, by prefix.
_UNITS = (
    ("peak_ee_z_hz", "Hz"),
    ("peak_ee_z", "m/m"),
    ("sag_m", "m"),
    ("move_residual", "m"),
    ("move_time_s", "s"),
    ("payload", "kg"),
    ("mass_frac", "fraction of the moving mass"),
    ("zeta", "-"),
)


def column_unit(name: str) -> str:
    """Unit of a sweep column (``Hz``, ``m/m``, ``m``, ...).

    Args:
        name: A sweep column name.
    """
    from platvib.apps.sweep_columns import column_unit as registered_unit

    unit = registered_unit(name)
    if unit is not None:
        return unit
    if name.endswith("_hz"):
        return "Hz"
    for prefix, unit in _UNITS:
        if name.startswith(prefix):
            return unit
    return ""


def grid_table(table, x: str, y: str, value: str, *, agg: str | None = None):
    """Pivot a sweep table into a grid: rows are ``y`` values, columns ``x`` values.

    Args:
        table: A sweep table (pandas DataFrame).
        x: Joint on the horizontal axis.
        y: Joint on the vertical axis.
        value: Column to map.
        agg: ``min``, ``max`` or ``mean`` when several rows share (x, y) (other joints vary).

    Raises:
        ArgumentError: an unknown column, x == y, rows sharing (x, y) without ``agg``.
        DataError: the table is not a grid over (x, y).
    """
    for name, what in ((x, "--x"), (y, "--y"), (value, "--value")):
        if name not in table.columns:
            cols = ", ".join(c for c in table.columns if c != "point")
            raise ArgumentError(f"no column {name!r} (columns: {cols})", field=what)
    if x == y:
        raise ArgumentError("--x and --y must differ", field="--y")
    n_x, n_y = table[x].nunique(), table[y].nunique()
    for name, count, what in ((x, n_x, "--x"), (y, n_y, "--y")):
        if count == 1 and len(table) > 1:
            raise ArgumentError(
                f"{name!r} has one value ({table[name].iloc[0]:g}) in every row: it was not "
                "swept; choose a swept joint",
                field=what,
            )
    # a grid over (x, y) has at most len(table) distinct (x, y) cells: refuse before pivoting
    # a random sweep (200k rows would ask for a 4e10-cell pivot)
    if n_x * n_y > 2 * len(table) + 16:
        raise DataError(
            f"not a grid sweep over ({x}, {y}): {len(table)} rows hold {n_x} values of {x} and "
            f"{n_y} of {y} (a random or Sobol sweep): map a --grid sweep over {x} and {y}"
        )
    dup = table.duplicated([x, y]).any()
    if dup and agg is None:
        raise ArgumentError(
            f"several rows share each ({x}, {y}) (other joints vary): pass --agg min, max or mean",
            field="--agg",
        )
    grid = table.pivot_table(index=y, columns=x, values=value, aggfunc=agg or "first", dropna=False)
    if grid.shape != (n_y, n_x) or grid.isna().to_numpy().mean() > 0.5:
        raise DataError(f"the sweep is not a grid over ({x}, {y}): use a --grid sweep")
    return grid.sort_index().sort_index(axis=1)


def _edges(centres: np.ndarray) -> np.ndarray:
    if centres.size == 1:
        return np.array([centres[0] - 0.5, centres[0] + 0.5])
    mid = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate(([2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]))


def heatmap(
    grid,
    x: str,
    y: str,
    value: str,
    *,
    x_unit: str = "rad",
    y_unit: str = "rad",
    path=None,
    title: str | None = None,
    cmap: str = "viridis",
):
    """Draw a heat map of a pivoted grid (from :func:`grid_table`).

    Args:
        grid: DataFrame with ``y`` values as index and ``x`` values as columns.
        x: Name of the horizontal joint.
        y: Name of the vertical joint.
        value: Name of the mapped column (for the colour-bar label).
        x_unit: Unit of x (``rad`` or ``m``).
        y_unit: Unit of y.
        path: PNG to write (the figure is closed), or None to return it open.
        title: Figure title.
        cmap: Matplotlib colour map.

    Returns:
        The matplotlib figure.
    """
    fig, axes = figure(1, 1, size=(7.5, 6.0))
    ax = axes[0, 0]
    xs = np.asarray(grid.columns, dtype=float)
    ys = np.asarray(grid.index, dtype=float)
    data = np.ma.masked_invalid(grid.to_numpy(dtype=float))
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), data, cmap=cmap, shading="flat")
    unit = column_unit(value)
    bar = fig.colorbar(mesh, ax=ax)
    bar.set_label(f"{value} [{unit}]" if unit else value)
    ax.set_xlabel(f"{x} [{x_unit}]" if x_unit else x)
    ax.set_ylabel(f"{y} [{y_unit}]" if y_unit else y)
    ax.set_title(title or f"{value} over {x}, {y}")
    if data.count():
        i = np.unravel_index(np.ma.argmin(data), data.shape)
        ax.plot(xs[i[1]], ys[i[0]], "wv", markeredgecolor="k", label=f"min {data.min():.4g}")
        j = np.unravel_index(np.ma.argmax(data), data.shape)
        ax.plot(xs[j[1]], ys[j[0]], "w^", markeredgecolor="k", label=f"max {data.max():.4g}")
        ax.legend(loc="upper right", fontsize="small", framealpha=0.8)
    save(fig, path)
    return fig


def sweep_map(table, x: str, y: str, value: str = "f1_hz", *, agg=None, path=None, **kwargs):
    """Pivot a sweep table and draw its heat map in one call (see :func:`heatmap`).

    Args:
        table: A sweep table (:func:`~platvib.apps.sweep.read_sweep`).
        x: The column on the x axis.
        y: The column on the y axis.
        value: The column drawn as colour.
        agg: How to aggregate rows per cell (``max``, ``min``, ``mean``), None for a grid.
        path: Where to write the figure (.png, .svg or .pdf), or None.
    """
    return heatmap(grid_table(table, x, y, value, agg=agg), x, y, value, path=path, **kwargs)
