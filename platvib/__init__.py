"""platvib: vibration analysis of mobile manipulators.

The front door: what a user calls, loaded lazily so that ``import platvib`` (and the command
line) stays cheap (no numpy, Pinocchio, python-control or matplotlib until a function needs
them; ``tests/test_house_rules.py`` checks it).

- :func:`load_model` (a built-in name or a TOML path) -> :class:`ModelSpec`
- :func:`linearize` -> :class:`LinearModel` at one configuration
- :func:`modes` -> :class:`Modes`; :func:`frf`, :func:`frf_input` (and
  :func:`frequency_grid`) -> :class:`FrequencyResponse`; :func:`frf_platform` (per unit
  platform acceleration) and :func:`platform_input_matrix`
- ground spectra: :func:`iso8608`, :func:`white`, :func:`psd_from_csv`, and
  :func:`response_statistics` / :func:`rms_response` under them
- :func:`sweep`, :func:`make_plan` / :func:`run_sweep` / :func:`read_sweep`: batches over
  configurations (Parquet)
- :func:`design_isolator` (with :class:`SearchBounds`): isolator stiffness and damping under a
  static-sag limit
- :func:`estimate`, :func:`estimate_record`: the stiffness observer on a record
- the errors and warnings of :mod:`platvib.errors` (``platvib.PlatvibError``, ...)
- topic front doors: :mod:`platvib.control`, :mod:`platvib.estimation`,
  :mod:`platvib.identify`, :mod:`platvib.modal`, :mod:`platvib.move`, :mod:`platvib.plot`
  (``platvib.control.lqg``, or ``from platvib.control import lqg``)

The layers, lowest first: :mod:`platvib.model` (the description), :mod:`platvib.analysis`
(the linear analysis), :mod:`platvib.apps` (sweeps, isolation, simulation, estimation),
:mod:`platvib.plot` (figures), :mod:`platvib.cli` (the command line). Deeper modules are
importable, but only the names here (and in the topic front doors) are the public API.
"""

from __future__ import annotations

import importlib

from platvib.errors import *  # noqa: F403 (cheap: no third-party import)
from platvib.errors import __all__ as _ERRORS

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_ENTRY_POINTS = {
    "load_model": "platvib.model.spec",
    "ModelSpec": "platvib.model.spec",
    "rocking": "platvib.model.platform",
    "linearize": "platvib.analysis.linear",
    "LinearModel": "platvib.analysis.linear",
    "modes": "platvib.analysis.modes",
    "Modes": "platvib.analysis.modes",
    "frf": "platvib.analysis.frf",
    "frf_input": "platvib.analysis.frf",
    "frf_wheels": "platvib.analysis.frf",
    "frequency_grid": "platvib.analysis.frf",
    "frf_platform": "platvib.analysis.platform_input",
    "platform_input_matrix": "platvib.analysis.platform_input",
    "FrequencyResponse": "platvib.analysis.frf",
    "iso8608": "platvib.analysis.excitation",
    "white": "platvib.analysis.excitation",
    "psd_from_csv": "platvib.analysis.excitation",
    "response_statistics": "platvib.analysis.excitation",
    "rms_response": "platvib.analysis.responses",
    "sweep": "platvib.apps.sweep",
    "make_plan": "platvib.apps.sweep",
    "run_sweep": "platvib.apps.sweep",
    "read_sweep": "platvib.apps.sweep",
    "design_isolator": "platvib.apps.isolation",
    "SearchBounds": "platvib.apps.isolation",
    "sample_configurations": "platvib.apps.isolation",
    "format_table": "platvib.apps.isolation",
    "estimate": "platvib.apps.estimation",
    "estimate_record": "platvib.apps.estimation",
    "sinestream": "platvib.apps.simulate",
}
#: Topic front doors, imported on first access (``platvib.control``).
_FRONT_DOORS = ("control", "estimation", "identify", "modal", "move", "plot")

__all__ = [*_ERRORS, "__version__", *_ENTRY_POINTS, *_FRONT_DOORS]


def __getattr__(name: str):  # PEP 562 lazy attributes
    if name in _FRONT_DOORS:
        return importlib.import_module(f"platvib.{name}")
    module = _ENTRY_POINTS.get(name)
    if module is None:
        raise AttributeError(f"module 'platvib' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_ENTRY_POINTS) | set(_FRONT_DOORS))
