"""Active and adaptive isolation: actuators across the isolator, controllers designed on
the linear model, their evaluation over the workspace and their proof in the time domain.

Modules: :mod:`.plant` (the linear model with actuators, sensors and the ISO 8608 floor as
a state-space system), :mod:`.loop` (controllers as linear systems, the closed loop, H2
RMS), :mod:`.designs` (skyhook, clipped skyhook, LQG), :mod:`.evaluate` (figures and
transmissibility at one configuration), :mod:`.schedule` (grid and observer scheduling),
:mod:`.workspace` (over the workspace against the best passive isolator, Pareto front),
:mod:`.semiactive` (the clipped skyhook by statistical linearisation), :mod:`.discrete` (the
LQG designed on the sampled plant), :mod:`.timedomain` (the nonlinear simulator with the
controller in the loop, :mod:`.runner` its sample loop), :mod:`.motion` (the same while the
arm moves along a joint trajectory) and :mod:`.adaptive` (the stiffness observer in the loop).

Example:
    >>> from platvib.model.spec import load_model
    >>> from platvib.apps.control import ControlSettings, evaluate_workspace
    >>> res = evaluate_workspace(load_model("paper"), ControlSettings(controller="lqr"))
    >>> res.closed_loop_stable
    True
"""

from platvib.apps.control.designs import ClippedSkyhook, Weights, lqg, lqr_gain, skyhook
from platvib.apps.control.evaluate import figures, transmissibility
from platvib.apps.control.loop import h2_rms, passive_controller
from platvib.apps.control.plant import ActivePlant
from platvib.apps.control.workspace import (
    CONTROLLERS,
    ControlSettings,
    ParetoFront,
    WorkspaceResult,
    best_passive,
    design_controller,
    evaluate_workspace,
    pareto,
)

__all__ = [
    "CONTROLLERS",
    "ActivePlant",
    "ClippedSkyhook",
    "ControlSettings",
    "ParetoFront",
    "Weights",
    "WorkspaceResult",
    "best_passive",
    "design_controller",
    "evaluate_workspace",
    "figures",
    "h2_rms",
    "lqg",
    "lqr_gain",
    "pareto",
    "passive_controller",
    "skyhook",
    "transmissibility",
]
