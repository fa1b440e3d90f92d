"""Sweep columns of a standard platform move (``sweep --move``) and of the payload axis.

``--move AXIS:DISTANCE:VMAX:AMAX`` (e.g. ``x:1:0.5:1``) adds, per configuration, the columns
of :data:`platvib.model.names.MOVE_COLUMNS`:

- ``move_residual_m``: the peak |deviation of the tool from its rest position relative to
  the platform| after the unshaped rest-to-rest move ends, the largest of ee_x, ee_y, ee_z
  [m] (``max(MoveResult.unshaped_residual)`` of :func:`platvib.apps.move.plan_move`);
- ``move_residual_shaped_m``: the same after the move shaped with ``--move-shaper`` (default
  ``zvd``: ``auto`` tries seven designs with a robustness check each, about 8x slower) [m];
- ``move_time_s``: the shaped move's duration [s].

Each row is one :func:`platvib.analysis.linear.linearize` and one
:func:`platvib.apps.move.plan_move` (no jerk-limited comparison): about 0.2 s a
configuration with ZVD, so a move sweep is a map of hundreds to thousands of poses, not of
millions. A statically unstable configuration gets NaN.

A ``payload`` grid axis (``--grid payload=0:5:6,...``) gives each row a payload mass [kg]
at the model's payload CoM with its inertia scaled to the mass
(:func:`platvib.model.payload.point_payload`; a point mass at the tool point when the model
has no payload), applied with :meth:`ModelSpec.with_payload`; 0 is the unloaded arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.errors import ArgumentError, PlatvibError, UnstableError
from platvib.model.names import MOVE_COLUMNS

__all__ = ["MOVE_SHAPER", "MoveColumns", "move_values", "parse_move", "payload_spec"]

#: Shaper of ``move_residual_shaped_m`` by default.
MOVE_SHAPER = "zvd"


@dataclass(frozen=True)
class MoveColumns:
    """The standard move of ``sweep --move``, validated when built.

    Attributes:
        axis: ``x``, ``y`` or ``yaw``.
        distance: Distance [m or rad].
        vmax: Speed limit [m/s or rad/s].
        amax: Acceleration limit [m/s^2 or rad/s^2].
        shaper: ``none``, ``auto`` or a designer name.
        robustness: Relative frequency error the shaper must tolerate.
        tolerance: Settle tolerance [m] (``auto``'s residual floor).
    """

    axis: str
    distance: float
    vmax: float
    amax: float
    shaper: str = MOVE_SHAPER
    robustness: float = 0.2
    tolerance: float = 1e-4

    def __post_init__(self) -> None:
        from platvib.analysis.platform_input import axis_index
        from platvib.apps.move.profiles import rest_to_rest
        from platvib.apps.move.shapers import DESIGNERS

        try:
            axis_index(self.axis)
            rest_to_rest(self.distance, self.vmax, self.amax)
        except PlatvibError as exc:
            raise ArgumentError(exc.message, field="move") from None
        if self.shaper not in ("none", "auto", *DESIGNERS):
            valid = ", ".join(("none", "auto", *DESIGNERS))
            raise ArgumentError(f"unknown shaper {self.shaper!r} (valid: {valid})", field="move")
        if not (math.isfinite(self.robustness) and 0 <= self.robustness < 0.9):
            raise ArgumentError(
                f"robustness must be in [0, 0.9), got {self.robustness:g}", field="move"
            )
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ArgumentError(
                f"tolerance must be positive [m], got {self.tolerance:g}", field="move"
            )

    def arguments(self) -> dict:
        """JSON-ready arguments (the manifest's ``move``)."""
        return {
            "axis": self.axis,
            "distance": self.distance,
            "vmax": self.vmax,
            "amax": self.amax,
            "shaper": self.shaper,
            "robustness": self.robustness,
            "tolerance": self.tolerance,
        }


def parse_move(text: str, shaper: str = MOVE_SHAPER) -> MoveColumns:
    """The move of ``--move AXIS:DISTANCE:VMAX:AMAX`` (e.g. ``x:1:0.5:1``).

    Args:
        text: The ``--move`` text.
        shaper: The shaper of ``move_residual_shaped_m``.

    Raises:
        ArgumentError: malformed text, an unknown axis, a bad limit or shaper.
    """
    parts = str(text).split(":")
    try:
        if len(parts) != 4:
            raise ValueError
        axis = parts[0].strip()
        distance, vmax, amax = (float(p) for p in parts[1:])
    except ValueError:
        raise ArgumentError(
            f"{text!r} is not AXIS:DISTANCE:VMAX:AMAX (e.g. x:1:0.5:1)", field="move"
        ) from None
    return MoveColumns(axis, distance, vmax, amax, shaper)


def payload_spec(spec, mass: float):
    """The model carrying a payload of ``mass`` [kg] (0: unloaded), as ``--payload KG``.

    Args:
        spec: The model.
        mass: Payload mass [kg], >= 0.
    """
    from platvib.model.payload import point_payload

    if mass == 0:
        return spec.with_payload(None)
    return spec.with_payload(point_payload(float(mass), spec.payload))


def move_values(spec, q: np.ndarray, move: MoveColumns) -> dict[str, np.ndarray]:
    """The move columns of N configurations of one model.

    Args:
        spec: The model (payload applied).
        q: Arm joint values ``(N, n_joints)`` [rad or m].
        move: The move.

    Returns:
        The columns of :data:`MOVE_COLUMNS`, each ``(N,)`` (NaN where unstable).
    """
    from platvib.analysis.linear import linearize
    from platvib.apps.move import plan_move

    out = {name: np.full(len(q), np.nan) for name in MOVE_COLUMNS}
    for row, qi in enumerate(np.asarray(q, dtype=float)):
        try:
            lin = linearize(spec, list(qi))
            r = plan_move(
                lin,
                move.axis,
                distance=move.distance,
                vmax=move.vmax,
                amax=move.amax,
                shaper=move.shaper,
                robustness=move.robustness,
                tolerance=move.tolerance,
                compare_jerk_limited=False,
            )
        except UnstableError:
            continue
        out[MOVE_COLUMNS[0]][row] = float(np.max(r.unshaped_residual))
        out[MOVE_COLUMNS[1]][row] = float(np.max(r.residual))
        out[MOVE_COLUMNS[2]][row] = r.move_time_s
    return out
