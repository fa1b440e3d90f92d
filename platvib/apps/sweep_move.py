"""Sweep columns of a standard platform move (``sweep --move``) and of the payload axis.

``--move AXIS:DISTANCE:VMAX:AMAX`` (e.g. ``x:1:0.5:1``) adds, per configuration, the columns
of :data:`platvib.model.names.MOVE_COLUMNS`:

- ``move_residual_m``: the peak |deviation of the tool from its rest position relative to
  the platform| after the unshaped rest-to-rest move ends, the largest of ee_x, ee_y, ee_z
  [m] (``max(MoveResult.unshaped_residual)`` of :func:`platvib.apps.move.plan_move`);
- ``move_residual_shaped_m``: the same after the move shaped with ``--move-shaper`` (default
  ``zvd``: ``auto`` tries up to seven designs with a robustness check each, some 10x slower)
  [m];
- ``move_time_s``: the shaped move's duration [s].

Each row is one :func:`platvib.analysis.linear.linearize`; with a named shaper the rows of
a chunk then go through one stacked residual computation
(:func:`platvib.apps.move.stacked.residuals_at_poses`, about 1-2 ms a configuration with ZVD),
with ``auto`` through its stacked choice (:func:`platvib.apps.move.stacked.auto_at_poses`:
``plan_move``'s choice and figures, its checks of many poses in one peak search; 15-20 ms a
configuration, most of it the optimised designs' linear programmes). A statically unstable
configuration gets NaN.

A ``payload`` grid axis (``--grid payload=0:5:6,...``) gives each row a payload mass [kg]
at the model's payload CoM with its inertia scaled to the mass
(:func:`platvib.model.payload.point_payload`; a point mass at the tool point when the model
has no payload), applied with :meth:`ModelSpec.with_payload`; 0 is the unloaded arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.analysis.statespace import check_stable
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

    A named shaper (ZVD by default) or none: every stable pose at once through
    :func:`platvib.apps.move.stacked.residuals_at_poses` (one stacked eigen-decomposition and
    peak search; the same figures as :func:`~platvib.apps.move.plan_move`'s to about 1e-10);
    ``auto``: through :func:`platvib.apps.move.stacked.auto_at_poses` (``plan_move``'s choice,
    the checks of many poses together).

    Args:
        spec: The model (payload applied).
        q: Arm joint values ``(N, n_joints)`` [rad or m].
        move: The move.

    Returns:
        The columns of :data:`MOVE_COLUMNS`, each ``(N,)`` (NaN where the pose is statically
        unstable: a mode that does not decay has no residual).
    """
    from platvib.analysis.linear import linearize

    out = {name: np.full(len(q), np.nan) for name in MOVE_COLUMNS}
    lins = [linearize(spec, list(qi)) for qi in np.asarray(q, dtype=float)]
    if not lins:
        return out
    stable = np.flatnonzero([_stable(lin) for lin in lins])
    for start in range(0, stable.size, MOVE_BLOCK):
        rows = stable[start : start + MOVE_BLOCK]
        unshaped, shaped, duration = _move_rows([lins[i] for i in rows], move)
        out[MOVE_COLUMNS[0]][rows] = unshaped
        out[MOVE_COLUMNS[1]][rows] = shaped
        out[MOVE_COLUMNS[2]][rows] = duration
    return out


def _stable(lin) -> bool:
    """Whether the pose is statically stable (:func:`platvib.analysis.statespace.check_stable`)."""
    try:
        check_stable(lin)
    except UnstableError:
        return False
    return True


#: Poses per stacked call of :func:`move_values` (the working arrays stay small).
MOVE_BLOCK = 256


def _move_rows(lins: list, move: MoveColumns) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unshaped and shaped residual (largest over ee_x/y/z) [m] and move time [s] of
    stable poses."""
    from platvib.apps.move.stacked import auto_at_poses, residuals_at_poses

    limits = dict(distance=move.distance, vmax=move.vmax, amax=move.amax)
    if move.shaper == "auto":
        r = auto_at_poses(
            lins, move.axis, **limits, robustness=move.robustness, tolerance=move.tolerance
        )
    else:
        r = residuals_at_poses(
            lins, move.axis, **limits, shaper=move.shaper, robustness=move.robustness
        )
    return r["unshaped_residual"].max(axis=1), r["residual"].max(axis=1), r["move_time_s"]
