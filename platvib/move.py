"""Platform moves and their residual vibration, the front door: ``from platvib.move import ...``.

The names a user calls, re-exported from :mod:`platvib.apps.move` and
:mod:`platvib.apps.simulate.drive` (where they live, with the rest of the machinery).

A move (each a :class:`~platvib.apps.move.profiles.Profile`):

- :func:`~platvib.apps.move.profiles.rest_to_rest`, :func:`~platvib.apps.move.profiles.from_csv`,
  :func:`~platvib.apps.move.profiles.shaped`, :func:`~platvib.apps.move.profiles.sampled`
- jerk-limited: :func:`~platvib.apps.move.jerk.ruckig_move`,
  :func:`~platvib.apps.move.jerk.ruckig_profile` (they need ruckig: ``pip install ".[move]"``)

Input shapers: :data:`~platvib.apps.move.shapers.DESIGNERS` (name -> designer),
:func:`~platvib.apps.move.shapers.design`, :class:`~platvib.apps.move.shapers.Mode`,
:class:`~platvib.apps.move.shapers.Shaper`, :func:`~platvib.apps.move.shapers.residual_vibration`.

The shaped move at one pose:

- :func:`~platvib.apps.move.plan.plan_move` -> :class:`~platvib.apps.move.plan.MoveResult`
- :func:`~platvib.apps.move.stacked.residuals_at_poses` (the residual over many poses)
- under them: :func:`~platvib.apps.move.plan.system_for` (the modal system along an axis, a
  :class:`~platvib.apps.move.response.ModalSystem`), :func:`~platvib.apps.move.plan.shaped_modes`,
  :func:`~platvib.apps.move.plan.robust_ratios`

Ground input: :func:`~platvib.apps.move.ground.bump_profile`,
:func:`~platvib.apps.move.ground.road_from_csv`, :func:`~platvib.apps.move.ground.ground_response`
-> :class:`~platvib.apps.move.ground.GroundResponse`.

The nonlinear drive:

- :func:`~platvib.apps.simulate.drive.simulate_drive` ->
  :class:`~platvib.apps.simulate.drive.DriveSimulation`
- :func:`~platvib.apps.move.schedule.scheduled_profile` (shapers scheduled on the modes along
  the arm's path, a :class:`~platvib.apps.move.schedule.ScheduledMove`) and
  :func:`~platvib.apps.move.schedule.compare_drives`

Importing this module loads numpy and the move layer (not scipy, Pinocchio or ruckig).
"""

from __future__ import annotations

from platvib.apps.move.ground import GroundResponse, bump_profile, ground_response, road_from_csv
from platvib.apps.move.jerk import ruckig_move, ruckig_profile
from platvib.apps.move.plan import (
    MoveResult,
    plan_move,
    robust_ratios,
    shaped_modes,
    system_for,
)
from platvib.apps.move.profiles import Profile, from_csv, rest_to_rest, sampled, shaped
from platvib.apps.move.response import ModalSystem
from platvib.apps.move.schedule import ScheduledMove, compare_drives, scheduled_profile
from platvib.apps.move.shapers import DESIGNERS, Mode, Shaper, design, residual_vibration
from platvib.apps.move.stacked import residuals_at_poses
from platvib.apps.simulate.drive import DriveSimulation, simulate_drive

__all__ = [
    "DESIGNERS",
    "DriveSimulation",
    "GroundResponse",
    "ModalSystem",
    "Mode",
    "MoveResult",
    "Profile",
    "ScheduledMove",
    "Shaper",
    "bump_profile",
    "compare_drives",
    "design",
    "from_csv",
    "ground_response",
    "plan_move",
    "residual_vibration",
    "residuals_at_poses",
    "rest_to_rest",
    "road_from_csv",
    "robust_ratios",
    "ruckig_move",
    "ruckig_profile",
    "sampled",
    "scheduled_profile",
    "shaped",
    "shaped_modes",
    "simulate_drive",
    "system_for",
]
