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
    "PLATFORM_DOFS",
    "RESERVED_NAMES",
    "TOOL_OUTPUTS",
    "URDF_ELEMENTS",
    "reserved_reason",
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

#: Every name a user's joint may not take (``link<N>`` is reserved too, as a pattern).
RESERVED_NAMES = frozenset(PLATFORM_DOFS + (GROUND_DOF,) + TOOL_OUTPUTS + URDF_ELEMENTS)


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
    return None
