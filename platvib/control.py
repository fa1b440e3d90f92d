"""Active and semi-active isolation, the front door: ``from platvib.control import lqg``.

The names a user calls, re-exported from :mod:`platvib.apps.control` (where they live, with
the rest of the machinery). Importing this module loads the control layer (python-control is
imported by the functions that need it).
"""

from __future__ import annotations

from platvib.apps.control import (
    CONTROLLERS,
    ActivePlant,
    ControlSettings,
    Weights,
    best_passive,
    design_controller,
    evaluate_workspace,
    figures,
    lqg,
    pareto,
    skyhook,
    transmissibility,
)
from platvib.apps.control.motion import simulate_moving_arm
from platvib.apps.control.timedomain import sampled_figures, simulate_closed_loop

__all__ = [
    "CONTROLLERS",
    "ActivePlant",
    "ControlSettings",
    "Weights",
    "best_passive",
    "design_controller",
    "evaluate_workspace",
    "figures",
    "lqg",
    "pareto",
    "sampled_figures",
    "simulate_closed_loop",
    "simulate_moving_arm",
    "skyhook",
    "transmissibility",
]
