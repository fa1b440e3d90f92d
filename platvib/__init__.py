"""platvib: vibration analysis of mobile manipulators.

The entry points, loaded lazily so that ``import platvib`` (and the command line) stays fast:
Pinocchio, python-control and matplotlib are imported only by the functions that need them.

- :func:`load_model` (a built-in name or a TOML path) -> :class:`~platvib.model.spec.ModelSpec`
- :func:`linearize` -> :class:`~platvib.analysis.linear.LinearModel` at one configuration
- :func:`modes`, :func:`frf` (and :func:`frequency_grid`): modes and frequency responses
- :func:`run_sweep` / :func:`read_sweep`: batches over configurations (Parquet)
- :func:`design_isolator`: isolator stiffness and damping under a static-sag limit
- :func:`estimate`: the stiffness observer on a record

The layers, lowest first: :mod:`platvib.model` (the description), :mod:`platvib.analysis`
(the linear analysis), :mod:`platvib.apps` (sweeps, isolation, simulation, estimation),
:mod:`platvib.plot` (figures), :mod:`platvib.cli` (the command line).
"""

from __future__ import annotations

import importlib

from platvib.errors import PlatvibError

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_ENTRY_POINTS = {
    "load_model": "platvib.model.spec",
    "ModelSpec": "platvib.model.spec",
    "linearize": "platvib.analysis.linear",
    "LinearModel": "platvib.analysis.linear",
    "modes": "platvib.analysis.modes",
    "frf": "platvib.analysis.frf",
    "frequency_grid": "platvib.analysis.frf",
    "run_sweep": "platvib.apps.sweep",
    "read_sweep": "platvib.apps.sweep",
    "design_isolator": "platvib.apps.isolation",
    "estimate": "platvib.apps.estimation",
}

__all__ = ["PlatvibError", "__version__", *_ENTRY_POINTS]


def __getattr__(name: str):  # PEP 562 lazy attributes
    module = _ENTRY_POINTS.get(name)
    if module is None:
        raise AttributeError(f"module 'platvib' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_ENTRY_POINTS))
