"""The table of extra sweep columns: a column is one registered function, in one module.

The batch engine's field groups (``f``, ``zeta``, ``mass``, ``peak``, ``sag``:
:data:`platvib.analysis.batch.FIELDS`) are computed together, vectorised, inside the engine.
Any other column of N configurations is a function ``compute(engine, q) -> (N,) array``
registered here with :func:`register_column` (its name, unit and help text), in the module
that defines it::

    from platvib.apps.sweep_columns import register_column

    @register_column("tool_height_m", unit="m", help="height of the tool over the ground [m]")
    def tool_height(engine, q):
        return engine.matrices(q).tool_position[:, 2]

and the module's name in :data:`COLUMN_MODULES` (or the function in this module).
``sweep(..., fields="f,tool_height_m")`` (``platvib sweep --fields``) then computes it beside
the engine's groups, :meth:`platvib.apps.sweep_plan.SweepPlan.columns` lists it, resume
compares it (it is one of the plan's ``fields``), and ``platvib map`` prints its unit: the
plan, the chunk loop, the command line's help and the map read this table. A registered
column is computed only when asked for (the default fields stay the engine's groups), and
its name may not be a joint's (checked when the plan is made).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from platvib.errors import ArgumentError

__all__ = [
    "COLUMN_MODULES",
    "SweepColumn",
    "column_unit",
    "compute_columns",
    "engine_fields",
    "parse_sweep_fields",
    "register_column",
    "registered_columns",
]


@dataclass(frozen=True)
class SweepColumn:
    """A registered sweep column.

    Attributes:
        name: The column's name in the table (its unit in the name where it has one).
        unit: Its unit, for figures (``m``, ``Hz``, ``-``).
        help: One line for the command line's ``--fields`` help and the manual.
        compute: ``compute(engine, q) -> (N,) array``: ``engine`` the
            :class:`platvib.analysis.batch.BatchEngine` of the model (``engine.spec``,
            ``engine.matrices(q)``), ``q`` the arm joint values ``(N, n_joints)``.
    """

    name: str
    unit: str
    help: str
    compute: Callable[..., Any]


#: Modules whose import registers columns (imported when the table is first read; this
#: module imports no numpy itself, so that the command line's help stays cheap).
COLUMN_MODULES: tuple[str, ...] = ()

_COLUMNS: dict[str, SweepColumn] = {}
_LOADED: list[bool] = []


def _table() -> dict[str, SweepColumn]:
    """The registry, after importing :data:`COLUMN_MODULES` once."""
    if not _LOADED:
        _LOADED.append(True)
        for module in COLUMN_MODULES:
            importlib.import_module(module)
    return _COLUMNS


def register_column(name: str, *, unit: str, help: str):
    """Decorator: register ``compute(engine, q)`` as the sweep column ``name``.

    Args:
        name: The column's name; not a field group of the engine, not a name platvib
            reserves (:func:`platvib.model.names.reserved_reason`), not registered yet.
        unit: Its unit (see :class:`SweepColumn`).
        help: One line of help.

    Raises:
        ArgumentError: a name already taken.
    """
    from platvib.analysis.batch import FIELDS
    from platvib.model.names import reserved_reason

    def add(compute: Callable[..., Any]) -> Callable[..., Any]:
        taken = name in FIELDS or name in _table() or not name.isidentifier()
        if taken or reserved_reason(name) is not None:
            raise ArgumentError(
                f"sweep column {name!r} is taken (an engine field group, a reserved name or "
                "a registered column) or not an identifier",
                field="name",
            )
        _COLUMNS[name] = SweepColumn(name, unit, help, compute)
        return compute

    return add


def registered_columns() -> tuple[SweepColumn, ...]:
    """The registered columns, in registration order."""
    return tuple(_table().values())


def parse_sweep_fields(fields: str | Sequence[str] | None) -> tuple[str, ...]:
    """A sweep's fields: the engine's groups in canonical order, then registered columns.

    Args:
        fields: Comma-separated names among the engine's groups
            (:data:`platvib.analysis.batch.FIELDS`) and the registered columns, a sequence of
            them, or None (the engine's groups, all of them).

    Raises:
        ArgumentError: an unknown name (the message lists the valid ones), or none given.
    """
    from platvib.analysis.batch import FIELDS, parse_fields

    if fields is None:
        return FIELDS
    table = _table()
    items = [f.strip() for f in fields.split(",")] if isinstance(fields, str) else list(fields)
    items = [f for f in items if f]
    extra = tuple(c for c in table if c in items)
    groups = [f for f in items if f not in table]
    if extra and not groups:
        return extra
    try:
        return parse_fields(groups) + extra
    except ArgumentError:
        valid = ", ".join([*FIELDS, *table])
        bad = next((f for f in groups if f not in FIELDS), None)
        what = f"unknown field {bad!r}" if bad else "no field given"
        raise ArgumentError(f"{what} (valid: {valid})", field="fields") from None


def engine_fields(fields: Sequence[str]) -> tuple[str, ...]:
    """The engine's field groups among a sweep's fields (the rest are registered columns).

    Args:
        fields: A sweep's fields (:func:`parse_sweep_fields`).
    """
    table = _table()
    return tuple(f for f in fields if f not in table)


def compute_columns(engine, q, fields: Sequence[str]) -> dict[str, Any]:
    """The registered columns among ``fields`` for N configurations.

    Args:
        engine: The model's :class:`platvib.analysis.batch.BatchEngine`.
        q: Arm joint values, ``(N, n_joints)`` [rad or m].
        fields: A sweep's fields (:func:`parse_sweep_fields`).

    Raises:
        ArgumentError: a column whose function does not return N values.
    """
    import numpy as np

    table = _table()
    out: dict[str, Any] = {}
    for name in fields:
        column = table.get(name)
        if column is None:
            continue
        values = np.asarray(column.compute(engine, q), dtype=float)
        if values.shape != (len(q),):
            raise ArgumentError(
                f"sweep column {name!r} returned shape {values.shape}, not ({len(q)},)",
                field="fields",
            )
        out[name] = values
    return out


def column_unit(name: str) -> str | None:
    """A registered column's unit, or None when ``name`` is not registered.

    Args:
        name: A column name.
    """
    column = _table().get(name)
    return None if column is None else column.unit
