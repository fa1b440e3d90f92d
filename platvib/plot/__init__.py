"""Figures (matplotlib stays behind this package; it is imported only when a figure is drawn).

Each topic has its own module; the names below are loaded lazily:

- :func:`bode` (``platvib.plot.responses``): Bode diagrams, several responses overlaid.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "bode": "platvib.plot.responses",
    "bode_files": "platvib.plot.responses",
    "convergence": "platvib.plot.estimation",
    "figure": "platvib.plot._base",
    "isolation_bode": "platvib.plot.isolation",
    "isolation_tradeoff": "platvib.plot.isolation",
    "save": "platvib.plot._base",
    "sinestream_check": "platvib.plot.timeseries",
    "time_history": "platvib.plot.timeseries",
    "mode_shapes": "platvib.plot.modeshapes",
    "animate_mode": "platvib.plot.modeshapes",
    "mode_shape_files": "platvib.plot.modeshapes",
    "heatmap": "platvib.plot.maps",
    "sweep_map": "platvib.plot.maps",
    "closed_loop_history": "platvib.plot.timeseries",
    "moving_arm_history": "platvib.plot.timeseries",
    "control_transmissibility": "platvib.plot.control",
    "pareto_front": "platvib.plot.control",
    "plot_design": "platvib.plot.identify",
    "plot_fit": "platvib.plot.identify",
    "move_history": "platvib.plot.move",
    "plot_modal": "platvib.plot.modal",
}


__all__ = [*_EXPORTS, "register"]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'platvib.plot' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def register(name: str, module: str) -> None:
    """Add a lazily loaded figure function (used by the topic modules' authors).

    Args:
        name: The figure function's name in :mod:`platvib.plot`.
        module: The module that defines it.
    """
    _EXPORTS[name] = module


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
