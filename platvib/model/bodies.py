"""The parts of a model: D-H links, platform, wheels, isolator mounts, isolator.

Frozen dataclasses validated when built (in Python or from a model file, see
:mod:`platvib.model.loading`); :class:`~platvib.model.modelspec.ModelSpec` assembles them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from platvib.errors import SpecError
from platvib.model.actuator import Actuator
from platvib.model.checks import (
    JOINT_TYPES,
    MAX_LINKS,
    Checker,
    _check_damping,
    check_inertia,
    check_joint_data,
)
from platvib.model.names import reserved_reason

__all__ = [
    "MOTIONS",
    "Isolator",
    "Link",
    "Mount",
    "Platform",
    "Wheel",
    "isolator_from_mounts",
]

#: Platform motions: the paper's heave only, or heave + pitch + roll (rocking platform).
MOTIONS = ("heave", "heave-pitch-roll")


@dataclass(frozen=True)
class Link:
    """One D-H row with the link it moves.

    Attributes:
        name: Joint (DOF) name.
        joint: ``"revolute"`` or ``"prismatic"``.
        theta: D-H theta offset [rad].
        d: D-H d [m] (offset added to the joint variable for prismatic rows).
        a: D-H a [m].
        alpha: D-H alpha [rad].
        mass: Link mass [kg].
        com: Centre of mass in this link's D-H frame [m].
        inertia: ixx, iyy, izz, ixy, ixz, iyz about the CoM, D-H frame axes [kg m^2].
        stiffness: Joint stiffness [N m/rad or N/m].
        damping: Absolute damping [N m s/rad or N s/m], or None.
        damping_ratio: Damping ratio, or None (exactly one of damping and damping_ratio is set).
        range: Joint range for sweeps [rad or m], or None.
    """

    name: str
    joint: str
    theta: float
    d: float
    a: float
    alpha: float
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]
    stiffness: float
    damping: float | None = None
    damping_ratio: float | None = None
    range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        _validate_obj(self, "link")


@dataclass(frozen=True)
class Platform:
    """The sprung platform body.

    Attributes:
        mass: Sprung mass [kg].
        inertia: About its CoM, platform axes: ixx, iyy, izz, ixy, ixz, iyz [kg m^2].
        height: D-H d of row I-S / U-S: platform CoM above the ground (or unsprung) frame [m].
        mount_xyz: Arm frame 0 in the platform frame, translation [m].
        mount_rpy: Arm frame 0 in the platform frame, roll-pitch-yaw [rad].
        motion: ``"heave"`` (the paper's model) or ``"heave-pitch-roll"``.
        wheels: Ground contact points (``[[platform.wheels]]``); may be empty for heave.
        size: Outer size of the platform box ``(lx, ly, lz)`` about its CoM [m], for
            drawings only (None: drawn at a schematic size).
    """

    mass: float
    inertia: tuple[float, float, float, float, float, float]
    height: float
    mount_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    motion: str = "heave"
    wheels: tuple[Wheel, ...] = ()
    size: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        _validate_obj(self, "platform")

    @property
    def rocking(self) -> bool:
        """True for ``motion = "heave-pitch-roll"`` (pitch and roll DOFs at the CoM)."""
        return self.motion == "heave-pitch-roll"


@dataclass(frozen=True)
class Wheel:
    """A ground contact point (rigid wheel, or wheel of the unsprung body).

    Attributes:
        xyz: Contact point in the platform CoM frame [m] (only x and y enter the
            small-angle kinematics: vertical motion ``z + y roll - x pitch``).
    """

    xyz: tuple[float, float, float]

    def __post_init__(self) -> None:
        _validate_obj(self, "wheel")


@dataclass(frozen=True)
class Mount:
    """One vertical isolator spring-damper between the unsprung and the sprung body.

    Attributes:
        xyz: Mount point in the platform CoM frame [m].
        stiffness: Vertical stiffness [N/m].
        damping: Absolute damping [N s/m], or None.
        damping_ratio: Damping ratio, or None; ``c_i = 2 zeta_i k_i sqrt(M[z_s, z_s] / sum k)``
            (the mount carries the share ``k_i / sum k`` of the sprung mass).
    """

    xyz: tuple[float, float, float]
    stiffness: float
    damping: float | None = None
    damping_ratio: float | None = None

    def __post_init__(self) -> None:
        _validate_obj(self, "mount")


@dataclass(frozen=True)
class Isolator:
    """The vibration isolator: an unsprung mass under a spring and damper.

    Attributes:
        unsprung_mass: Unsprung mass [kg].
        unsprung_inertia: Its inertia about its CoM [kg m^2] (6 values).
        stiffness: Isolator stiffness [N/m].
        damping: Isolator damping [N s/m], or None.
        damping_ratio: Isolator damping ratio (on the sprung mass M[z_s, z_s]), or None.
        tyre_stiffness: Tyre stiffness [N/m]; when given, z_u is free (quarter car).
        tyre_damping: Tyre damping [N s/m] (default 0). With several wheels the tyre
            stiffness and damping are the totals, split equally over the wheels.
        mounts: The isolator mounts (``[[isolator.mounts]]``); empty for the one-mount
            shorthand. With mounts, ``stiffness`` is their sum and ``damping`` their sum
            (or ``damping_ratio`` their stiffness-weighted mean): the heave equivalent.
        actuator: The active isolator's actuator and sensors (``[isolator.actuator]``,
            :class:`platvib.model.actuator.Actuator`), or None.
    """

    unsprung_mass: float
    unsprung_inertia: tuple[float, float, float, float, float, float]
    stiffness: float
    damping: float | None = None
    damping_ratio: float | None = None
    tyre_stiffness: float | None = None
    tyre_damping: float = 0.0
    mounts: tuple[Mount, ...] = ()
    actuator: Actuator | None = None

    def __post_init__(self) -> None:
        _validate_obj(self, "isolator")

    @property
    def has_tyre(self) -> bool:
        """True when the unsprung mass stands on a tyre spring (z_u free)."""
        return self.tyre_stiffness is not None


# --------------------------------------------------------------------------- validation


def _validate_obj(obj: Any, kind: str) -> None:
    """Validate a dataclass built directly in Python (the loader checks files field by field)."""
    chk = Checker(getattr(obj, "source", None))
    if kind == "link":
        if obj.joint not in JOINT_TYPES:
            raise chk.fail("joint", f"must be one of {', '.join(JOINT_TYPES)}, got {obj.joint!r}")
        for key in ("theta", "d", "a", "alpha"):
            chk.value(getattr(obj, key), key)
        chk.value(obj.mass, "mass", positive=True)
        if len(obj.com) != 3:
            raise chk.fail("com", "must have 3 elements")
        for i, v in enumerate(obj.com):
            chk.value(v, f"com[{i}]")
        check_inertia(obj.inertia, file=None, fieldname="inertia")
        check_joint_data(chk, obj)
        if not isinstance(obj.name, str) or not obj.name.isidentifier():
            raise chk.fail("name", f"must be an identifier (letters, digits, _), got {obj.name!r}")
    elif kind == "platform":
        chk.value(obj.mass, "mass", positive=True)
        check_inertia(obj.inertia, file=None, fieldname="inertia")
        chk.value(obj.height, "height")
        if obj.motion not in MOTIONS:
            raise chk.fail("motion", f"must be one of {', '.join(MOTIONS)}, got {obj.motion!r}")
        for i, wheel in enumerate(obj.wheels):
            if not isinstance(wheel, Wheel):
                raise chk.fail(f"wheels[{i}]", "must be a Wheel")
        if obj.size is not None:
            if len(obj.size) != 3:
                raise chk.fail("size", "must have 3 elements [lx, ly, lz] [m]")
            for i, v in enumerate(obj.size):
                chk.value(v, f"size[{i}]", positive=True, maximum=1e3)
    elif kind == "wheel":
        _check_xyz(chk, obj.xyz, "xyz")
    elif kind == "mount":
        _check_xyz(chk, obj.xyz, "xyz")
        chk.value(obj.stiffness, "stiffness", positive=True, maximum=1e15)
        _check_damping(chk, obj.damping, obj.damping_ratio, "")
    elif kind == "isolator":
        _check_mount_summary(chk, obj)
        chk.value(obj.unsprung_mass, "unsprung_mass", positive=True)
        check_inertia(obj.unsprung_inertia, file=None, fieldname="unsprung_inertia")
        chk.value(obj.stiffness, "stiffness", positive=True, maximum=1e15)
        _check_damping(chk, obj.damping, obj.damping_ratio, "")
        if obj.tyre_stiffness is not None:
            chk.value(obj.tyre_stiffness, "tyre_stiffness", positive=True, maximum=1e15)
        chk.value(obj.tyre_damping, "tyre_damping", nonnegative=True, maximum=1e15)
    elif kind == "model":
        why = _bad_model_name(obj.name)
        if why:
            raise chk.fail("name", f"model name {str(obj.name)[:60]!r} {why}")
        chk.value(obj.gravity, "gravity", nonnegative=True, maximum=1e3)
        if not obj.links and obj.arm is None:
            raise chk.fail("links", "the arm needs at least one [[links]] row")
        if obj.links and obj.arm is not None:
            raise chk.fail("arm", "give a URDF arm or D-H links, not both")
        if len(obj.links) > MAX_LINKS:
            raise chk.fail("links", f"{len(obj.links)} links exceed the cap of {MAX_LINKS}")
        seen: set[str] = set()
        for i, link in enumerate(obj.links):
            why = "is used twice" if link.name in seen else reserved_reason(link.name)
            if why:
                raise chk.fail(f"links[{i}].name", f"joint name {link.name!r} {why}")
            seen.add(link.name)
        _check_rocking(chk, obj)
        for cname, values in obj.configurations.items():
            if len(values) != len(obj.joints):
                raise chk.fail(
                    f"configurations.{cname}",
                    f"needs {len(obj.joints)} values (one per link), got {len(values)}",
                )


#: Characters a model name may not hold: it reaches file names (``/``, ``\\``), plot titles
#: (``$`` starts matplotlib mathtext) and generated XML.
_NAME_FORBIDDEN = set("/\\$")
#: Longest model name [characters].
MAX_NAME = 128


def _bad_model_name(name: Any) -> str | None:
    """Why a model name is unusable, or None."""
    if not isinstance(name, str) or not name.strip():
        return "must be non-empty text"
    if len(name) > MAX_NAME:
        return f"is {len(name)} characters long (at most {MAX_NAME})"
    if not name.isprintable() or any(c in _NAME_FORBIDDEN for c in name):
        return "may not hold control characters, '/', '\\' or '$' (it names files and plots)"
    return None


def _check_xyz(chk: Checker, xyz: Any, fieldname: str) -> None:
    if len(xyz) != 3:
        raise chk.fail(fieldname, f"must have 3 elements, got {len(xyz)}")
    for i, v in enumerate(xyz):
        chk.value(v, f"{fieldname}[{i}]")


def _plane_rank(points: Sequence[Sequence[float]]) -> int:
    """Rank of the rows ``[1, -x, y]``: 3 when the points span a plane (not all on one line)."""
    import numpy as np

    if not points:
        return 0
    rows = np.array([[1.0, -p[0], p[1]] for p in points])
    scale = max(1.0, float(np.abs(rows).max()))
    return int(np.linalg.matrix_rank(rows, tol=1e-9 * scale * len(points)))


def _check_rocking(chk: Checker, spec: Any) -> None:
    """Heave-pitch-roll needs wheels (and mounts) that carry pitch and roll."""
    plat, iso = spec.platform, spec.isolator
    where = "links" if spec.arm is None else "arm.joints"
    for i, joint in enumerate(spec.joints):
        why = reserved_reason(joint.name)
        if why:
            raise chk.fail(f"{where}[{i}].name", f"joint name {joint.name!r} {why}")
    if not plat.rocking:
        return
    how = "points not all on one line, e.g. four corners"
    if _plane_rank([w.xyz for w in plat.wheels]) < 3:
        raise chk.fail(
            "platform.wheels",
            f"motion = 'heave-pitch-roll' needs at least 3 [[platform.wheels]] ({how}): "
            f"{len(plat.wheels)} given cannot carry pitch and roll",
        )
    if iso is not None and _plane_rank([m.xyz for m in iso.mounts]) < 3:
        raise chk.fail(
            "isolator.mounts",
            f"motion = 'heave-pitch-roll' needs at least 3 [[isolator.mounts]] ({how}): "
            f"{len(iso.mounts)} given cannot carry pitch and roll",
        )


def _mount_summary(mounts: Sequence[Mount]) -> tuple[float, float | None, float | None]:
    """Heave equivalent of mounts: total stiffness, total damping or weighted damping ratio."""
    k_total = math.fsum(m.stiffness for m in mounts)
    kinds = {m.damping is None for m in mounts}
    if len(kinds) > 1:
        raise SpecError(
            "all mounts must give damping, or all damping_ratio (not a mix)",
            field="mounts",
        )
    if mounts[0].damping is not None:
        return k_total, math.fsum(m.damping for m in mounts), None
    ratios = {m.damping_ratio for m in mounts}
    if len(ratios) == 1:
        return k_total, None, mounts[0].damping_ratio
    return k_total, None, math.fsum(m.damping_ratio * m.stiffness for m in mounts) / k_total


def _check_mount_summary(chk: Checker, iso: Any) -> None:
    if not iso.mounts:
        return
    for i, m in enumerate(iso.mounts):
        if not isinstance(m, Mount):
            raise chk.fail(f"mounts[{i}]", "must be a Mount")
    k_total, c_total, ratio = _mount_summary(iso.mounts)
    ok = math.isclose(iso.stiffness, k_total, rel_tol=1e-9)
    if c_total is not None:
        ok = ok and iso.damping is not None and math.isclose(iso.damping, c_total, rel_tol=1e-9)
    else:
        ok = ok and iso.damping_ratio is not None
        ok = ok and math.isclose(iso.damping_ratio, ratio, rel_tol=1e-9, abs_tol=1e-15)
    if not ok:
        raise chk.fail(
            "stiffness",
            "with mounts, stiffness/damping must be the mounts' heave equivalent "
            "(use spec.with_isolator(...) or spec.with_mounts(...) to change them)",
        )


def isolator_from_mounts(
    iso: Isolator, mounts: tuple[Mount, ...], *, file: str | None = None
) -> Isolator:
    """The isolator with these mounts and its heave-equivalent stiffness and damping.

    Args:
        iso: The isolator (unsprung body, tyre).
        mounts: The mounts that replace its spring and damper.
        file: The model file, for error messages.
    """
    try:
        k_total, c_total, ratio = _mount_summary(mounts)
    except SpecError as exc:
        raise SpecError(exc.message, file=file, field="isolator.mounts") from None
    return dataclasses.replace(
        iso, mounts=mounts, stiffness=k_total, damping=c_total, damping_ratio=ratio
    )


def _scaled_mounts(iso: Isolator, changes: Mapping[str, Any]) -> tuple[Mount, ...]:
    """Mounts changed so that their heave equivalent is the isolator ``changes`` asks for.

    A new total stiffness scales every mount's stiffness; a damping ratio goes to every
    mount; a total damping is shared in proportion to the (new) mount stiffness.
    """
    mounts = list(iso.mounts)
    if changes.get("stiffness") is not None:
        factor = float(changes["stiffness"]) / iso.stiffness
        mounts = [dataclasses.replace(m, stiffness=m.stiffness * factor) for m in mounts]
    if changes.get("damping_ratio") is not None:
        z = float(changes["damping_ratio"])
        mounts = [dataclasses.replace(m, damping=None, damping_ratio=z) for m in mounts]
    elif changes.get("damping") is not None:
        c = float(changes["damping"])
        k_total = math.fsum(m.stiffness for m in mounts)
        mounts = [
            dataclasses.replace(m, damping=c * m.stiffness / k_total, damping_ratio=None)
            for m in mounts
        ]
    return tuple(mounts)
