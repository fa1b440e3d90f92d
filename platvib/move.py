"""Platform moves and their residual vibration, the front door: ``from platvib.move import ...``.

The names a user calls, re-exported from :mod:`platvib.apps.move` and
:mod:`platvib.apps.simulate.drive` (where they live, with the rest of the machinery):

- a move: :func:`rest_to_rest`, :func:`from_csv`, :func:`shaped`, :func:`sampled` (each a
  :class:`Profile`); jerk-limited moves :func:`ruckig_move`, :func:`ruckig_profile` (ruckig
  is imported by them: ``pip install ruckig``)
- input shapers: :data:`DESIGNERS` (name -> designer), :func:`design`, :class:`Mode`,
  :class:`Shaper`, :func:`residual_vibration`
- the shaped move at one pose: :func:`plan_move` -> :class:`MoveResult`;
  :func:`residuals_at_poses`, and under it :func:`system_for` (the modal system along an
  axis, a :class:`ModalSystem`), :func:`shaped_modes`, :func:`robust_ratios`
- ground input: :func:`bump_profile`, :func:`road_from_csv`, :func:`ground_response` ->
  :class:`GroundResponse`
- the nonlinear drive: :func:`simulate_drive` -> :class:`DriveSimulation`;
  :func:`scheduled_profile` (shapers scheduled along the arm's path, a
  :class:`ScheduledMove`) and :func:`compare_drives`

Importing this module loads numpy and the move layer (not Pinocchio, not ruckig).
"""

from __future__ import annotations

from platvib.apps.move.ground import GroundResponse, bump_profile, ground_response, road_from_csv
from platvib.apps.move.jerk import ruckig_move, ruckig_profile
from platvib.apps.move.plan import (
    MoveResult,
    plan_move,
    residuals_at_poses,
    robust_ratios,
    shaped_modes,
    system_for,
)
from platvib.apps.move.profiles import Profile, from_csv, rest_to_rest, sampled, shaped
from platvib.apps.move.response import ModalSystem
from platvib.apps.move.schedule import ScheduledMove, compare_drives, scheduled_profile
from platvib.apps.move.shapers import DESIGNERS, Mode, Shaper, design, residual_vibration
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
