"""Names platvib generates, and so reserves: DOFs, outputs, URDF links and joints.

The generated URDF (:mod:`platvib.model.urdf`) and the Pinocchio model built from it share
one namespace of frames (links and joints alike), and the linear model's DOFs and outputs
share one namespace of names. A user's joint may not take any of these names: this module is
the one list the model-file parser, the URDF arm reader and the URDF writer all use.
"""

from __future__ import annotations

import re

__all__ = [
    "GROUND_DOF",
    "MODE_COLUMNS",
    "MOVE_COLUMNS",
    "PAYLOAD_COLUMN",
    "PLATFORM_DOFS",
    "POINT_COLUMN",
    "RESERVED_NAMES",
    "SCALAR_COLUMNS",
    "TOOL_OUTPUTS",
    "URDF_ELEMENTS",
    "reserved_reason",
    "sweep_columns",
]

#: Heave DOFs of the unsprung body and of the sprung platform.
HEAVE_DOFS = ("z_u", "z_s")
#: Pitch and roll DOFs of a rocking platform (sprung ``_s``, unsprung ``_u``).
ROCKING_DOFS = ("pitch_s", "roll_s", "pitch_u", "roll_u")
#: Every platform DOF.
PLATFORM_DOFS = HEAVE_DOFS + ROCKING_DOFS
#: The ground input under a tyre.
GROUND_DOF = "z_g"
#: Outputs of the tool point (absolute displacement in the ground frame).
TOOL_OUTPUTS = ("ee_x", "ee_y", "ee_z")

#: URDF links and fixed joints the generator writes.
WORLD_LINK = "world"
UNSPRUNG_LINK = "unsprung"
PLATFORM_LINK = "platform"
TOOL_LINK = "tool"
TOOL_JOINT = "tool_joint"
ARM_MOUNT_JOINT = "arm_mount"
#: Prefix of the links (and fixed joints) of a URDF arm spliced into the generated file.
ARM_PREFIX = "arm/"


def dh_link_name(index: int) -> str:
    """Name of the URDF link moved by the ``index``-th D-H row (1-based)."""
    return f"link{index}"


def rocking_frames(body: str) -> tuple[str, str]:
    """The two intermediate links between heave, pitch and roll of a rocking ``body``."""
    return f"{body}_heave", f"{body}_pitch"


URDF_ELEMENTS = (
    WORLD_LINK,
    UNSPRUNG_LINK,
    PLATFORM_LINK,
    *rocking_frames(UNSPRUNG_LINK),
    *rocking_frames(PLATFORM_LINK),
    TOOL_LINK,
    TOOL_JOINT,
    ARM_MOUNT_JOINT,
)
_DH_LINK = re.compile(r"link\d+\Z")

#: Columns of a sweep table (:mod:`platvib.analysis.batch`, :mod:`platvib.apps.sweep`) beside
#: the joint values, which share the table's namespace with them: the configuration index,
#: one column per mode by field group (``{}`` is the mode number, from 1), and the
#: one-column field groups.
POINT_COLUMN = "point"
MODE_COLUMNS = {"f": "f{}_hz", "zeta": "zeta{}", "mass": "mass_frac{}"}
SCALAR_COLUMNS = {
    "peak": ("peak_ee_z", "peak_ee_z_hz", "peak_ee_z_at_edge"),
    "sag": ("sag_m",),
}
#: The payload mass of a sweep with a ``payload`` grid axis [kg]: a column beside the joints.
PAYLOAD_COLUMN = "payload"
#: Columns of ``sweep --move``: the peak |tool deviation| after the unshaped and the shaped
#: standard move [m], and the shaped move's duration [s].
MOVE_COLUMNS = ("move_residual_m", "move_residual_shaped_m", "move_time_s")
_MODE_COLUMN = re.compile(
    "|".join(re.escape(t).replace(r"\{\}", "[0-9]+") for t in MODE_COLUMNS.values()) + r"\Z"
)
_SCALAR_COLUMNS = frozenset(
    [c for cols in SCALAR_COLUMNS.values() for c in cols] + [PAYLOAD_COLUMN, *MOVE_COLUMNS]
)


def sweep_columns(fields, n_modes: int) -> list[str]:
    """The computed columns of a sweep table, in order, for these field groups.

    Args:
        fields: Field groups in canonical order (``f``, ``zeta``, ``mass``, ``peak``, ``sag``).
        n_modes: Number of modes (free DOFs).
    """
    cols: list[str] = []
    for group in fields:
        if group in MODE_COLUMNS:
            cols += [MODE_COLUMNS[group].format(r + 1) for r in range(n_modes)]
        else:
            cols += list(SCALAR_COLUMNS[group])
    return cols


#: Every name a user's joint may not take (``link<N>`` and the per-mode sweep columns
#: ``f<N>_hz``, ``zeta<N>``, ``mass_frac<N>`` are reserved too, as patterns).
RESERVED_NAMES = (
    frozenset(PLATFORM_DOFS + (GROUND_DOF,) + TOOL_OUTPUTS + URDF_ELEMENTS + (POINT_COLUMN,))
    | _SCALAR_COLUMNS
)


def reserved_reason(name: str) -> str | None:
    """Why a joint may not be called ``name``, or None if it may.

    Args:
        name: A joint name from a model file or a URDF.

    Returns:
        A short reason (for an error message), or None.
    """
    if name in PLATFORM_DOFS or name == GROUND_DOF:
        return "is reserved (a platform degree of freedom)"
    if name in TOOL_OUTPUTS:
        return "is reserved (a tool output)"
    if name in URDF_ELEMENTS or _DH_LINK.match(name) or name.startswith(ARM_PREFIX):
        return "is reserved (the name of a link or joint of the generated URDF)"
    if name == POINT_COLUMN or name in _SCALAR_COLUMNS or _MODE_COLUMN.match(name):
        return "is reserved (a column of sweep tables, which hold the joint values beside it)"
    return None
