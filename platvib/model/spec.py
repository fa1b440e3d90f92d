"""Model files: the frozen, validated description of a platform + isolator + arm.

A model file is TOML (``../shared/design.md`` fixes the field names). Everything
is checked here, before Pinocchio sees it: Pinocchio does not validate inertia,
and urdfdom silently loads a zero mass for an inertial it cannot parse. Each
error names the file, the field (e.g. ``links[3].inertia``) and the problem.

Example:
    >>> from platvib.model.spec import load_model
    >>> spec = load_model("paper")
    >>> spec.dof_names()
    ('z_u', 'z_s', 'theta1', 'theta2', 'theta3', 'theta4', 'theta5', 'theta6')
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from platvib.errors import ModelNotFoundError, SpecError
from platvib.model.checks import (
    JOINT_TYPES,
    MAX_LINKS,
    Checker,
    _check_damping,
    check_inertia,
    check_joint_data,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Directory of the built-in model files shipped inside the package.
BUILTIN_DIR = Path(__file__).parent / "builtin"

#: Platform motions: the paper's heave only, or heave + pitch + roll (rocking platform).
MOTIONS = ("heave", "heave-pitch-roll")


def builtin_models() -> list[str]:
    """Names of the built-in model files."""
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


# --------------------------------------------------------------------------- helpers


# --------------------------------------------------------------------------- dataclasses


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
    """

    unsprung_mass: float
    unsprung_inertia: tuple[float, float, float, float, float, float]
    stiffness: float
    damping: float | None = None
    damping_ratio: float | None = None
    tyre_stiffness: float | None = None
    tyre_damping: float = 0.0
    mounts: tuple[Mount, ...] = ()

    def __post_init__(self) -> None:
        _validate_obj(self, "isolator")

    @property
    def has_tyre(self) -> bool:
        """True when the unsprung mass stands on a tyre spring (z_u free)."""
        return self.tyre_stiffness is not None


@dataclass(frozen=True)
class ModelSpec:
    """A whole model: platform, optional isolator, arm links, named configurations.

    Attributes:
        name: Model name.
        description: One line.
        gravity: Gravitational acceleration along -z [m/s^2]; 0 disables gravity stiffness.
        platform: The platform.
        isolator: The isolator, or None (rigid wheels: Table I model).
        links: The arm's D-H rows, in order.
        configurations: Named arm configurations (one value per link).
        source: File the spec was read from, for error messages.
        arm: A URDF arm (:class:`platvib.model.arm.UrdfArm`, from an ``[arm]`` table) instead of
            D-H ``links`` (then empty), or None.
    """

    name: str
    description: str
    gravity: float
    platform: Platform
    isolator: Isolator | None
    links: tuple[Link, ...]
    configurations: Mapping[str, tuple[float, ...]] = field(default_factory=dict, hash=False)
    source: str | None = field(default=None, compare=False)
    arm: Any = None

    def __post_init__(self) -> None:
        _validate_obj(self, "model")

    # --- names --------------------------------------------------------------
    @property
    def variant(self) -> str:
        """``"isolated"`` with an isolator, else ``"rigid"``."""
        return "isolated" if self.isolator is not None else "rigid"

    @property
    def joints(self) -> tuple[Link, ...]:
        """The arm joints in chain order: objects with ``name``, ``joint`` (revolute/prismatic),
        ``stiffness``, ``damping``, ``damping_ratio`` and ``range``. For a D-H arm these are the
        links themselves; use this (not ``links``) wherever only joint data is needed, so that
        arms described otherwise (e.g. from a URDF) work too."""
        return self.arm.joints if self.arm is not None else self.links

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the arm joints, in chain order."""
        return tuple(j.name for j in self.joints)

    def platform_dof_names(self) -> tuple[str, ...]:
        """Names of the platform DOFs in chain order (``z_u``, ``z_s``; with
        ``motion = "heave-pitch-roll"`` each body also has ``pitch_*`` and ``roll_*``)."""
        if self.platform.rocking:
            sprung = ("z_s", "pitch_s", "roll_s")
            return (("z_u", "pitch_u", "roll_u") + sprung) if self.isolator is not None else sprung
        return ("z_u", "z_s") if self.isolator is not None else ("z_s",)

    def prescribed_dof_names(self) -> tuple[str, ...]:
        """Chain DOFs that follow the ground (empty under tyres, where the input is ``z_g``).

        Rigid wheels: the sprung platform's ``z_s`` (and ``pitch_s``, ``roll_s``); with the
        isolator: the unsprung body's ``z_u`` (and ``pitch_u``, ``roll_u``).
        """
        inp = self.input_dof()
        if inp == "z_g":
            return ()
        if not self.platform.rocking:
            return (inp,)
        return ("z_s", "pitch_s", "roll_s") if inp == "z_s" else ("z_u", "pitch_u", "roll_u")

    def dof_names(self) -> tuple[str, ...]:
        """All DOF names in chain (and Pinocchio velocity) order."""
        return self.platform_dof_names() + self.joint_names

    def input_dof(self) -> str:
        """Name of the prescribed input: ``z_s``, ``z_u`` or ``z_g`` (ground under the tyre)."""
        if self.isolator is None:
            return "z_s"
        return "z_g" if self.isolator.has_tyre else "z_u"

    def free_dof_names(self) -> tuple[str, ...]:
        """DOFs that are free (not prescribed), in chain order."""
        fixed = self.prescribed_dof_names()
        return tuple(n for n in self.dof_names() if n not in fixed)

    # --- variants -----------------------------------------------------------
    def rigid(self) -> ModelSpec:
        """This model without its isolator (Table I: rigid wheels)."""
        return dataclasses.replace(self, isolator=None)

    def without_gravity(self) -> ModelSpec:
        """This model with gravity 0 (the seed paper's model)."""
        return dataclasses.replace(self, gravity=0.0)

    def with_isolator(self, **changes: Any) -> ModelSpec:
        """This model with isolator fields replaced (e.g. ``stiffness=...``)."""
        if self.isolator is None:
            raise SpecError(
                "the model has no [isolator] section", file=self.source, field="isolator"
            )
        if "damping" in changes and "damping_ratio" not in changes:
            changes["damping_ratio"] = None
        if "damping_ratio" in changes and "damping" not in changes:
            changes["damping"] = None
        if self.isolator.mounts and "mounts" not in changes:
            changes["mounts"] = _scaled_mounts(self.isolator, changes)
        return dataclasses.replace(self, isolator=dataclasses.replace(self.isolator, **changes))

    def with_mounts(
        self,
        stiffness: float | None = None,
        damping: float | None = None,
        damping_ratio: float | None = None,
    ) -> ModelSpec:
        """Symmetric mounts: every mount gets one stiffness and one damping (``platvib isolate``).

        Args:
            stiffness: Stiffness of each mount [N/m] (None: keep).
            damping: Damping of each mount [N s/m] (exclusive with ``damping_ratio``).
            damping_ratio: Damping ratio of each mount.

        Raises:
            SpecError: the model has no ``[[isolator.mounts]]``.
        """
        if self.isolator is None or not self.isolator.mounts:
            raise SpecError(
                "the model has no [[isolator.mounts]]", file=self.source, field="isolator.mounts"
            )
        if damping is not None and damping_ratio is not None:
            raise SpecError("give damping or damping_ratio, not both", field="isolator.mounts")
        mounts = []
        for m in self.isolator.mounts:
            ch: dict[str, Any] = {}
            if stiffness is not None:
                ch["stiffness"] = float(stiffness)
            if damping is not None:
                ch.update(damping=float(damping), damping_ratio=None)
            if damping_ratio is not None:
                ch.update(damping=None, damping_ratio=float(damping_ratio))
            mounts.append(dataclasses.replace(m, **ch))
        iso = isolator_from_mounts(self.isolator, tuple(mounts), file=self.source)
        return dataclasses.replace(self, isolator=iso)

    def configuration(
        self, name: str | None = None, q: Sequence[float] | None = None
    ) -> tuple[float, ...]:
        """Arm joint values [rad or m] from a configuration name or explicit values.

        Args:
            name: A name of ``[configurations]`` (default ``"default"``, else all zeros).
            q: Explicit values, one per link (overrides ``name``).

        Raises:
            ConfigurationError: unknown name, wrong length, non-finite value.
        """
        from platvib.errors import ConfigurationError

        n = len(self.joints)
        if q is not None:
            values = tuple(float(v) for v in q)
            if len(values) != n:
                raise ConfigurationError(
                    f"needs {n} values (one per joint: {', '.join(self.joint_names)}), "
                    f"got {len(values)}",
                    file=self.source,
                    field="q",
                )
            if not all(math.isfinite(v) for v in values):
                raise ConfigurationError("values must be finite", file=self.source, field="q")
            return values
        if name is None:
            return self.configurations.get("default", (0.0,) * n)
        if name not in self.configurations:
            known = ", ".join(sorted(self.configurations)) or "none"
            raise ConfigurationError(
                f"unknown configuration {name!r} (known: {known})",
                file=self.source,
                field="configurations",
            )
        return self.configurations[name]

    def joint_range(self, name: str) -> tuple[float, float]:
        """Range of an arm joint for sweeps [rad or m]; default [-pi, pi]."""
        for joint in self.joints:
            if joint.name == name:
                return joint.range if joint.range is not None else (-math.pi, math.pi)
        from platvib.errors import ConfigurationError

        raise ConfigurationError(
            f"no joint {name!r} (joints: {', '.join(self.joint_names)})",
            file=self.source,
            field="joint",
        )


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
        chk.value(obj.gravity, "gravity", nonnegative=True, maximum=1e3)
        if not obj.links and obj.arm is None:
            raise chk.fail("links", "the arm needs at least one [[links]] row")
        if obj.links and obj.arm is not None:
            raise chk.fail("arm", "give a URDF arm or D-H links, not both")
        if len(obj.links) > MAX_LINKS:
            raise chk.fail("links", f"{len(obj.links)} links exceed the cap of {MAX_LINKS}")
        seen: set[str] = set()
        reserved = {"z_u", "z_s", "z_g", "ee_x", "ee_y", "ee_z"}
        for i, link in enumerate(obj.links):
            if link.name in seen or link.name in reserved:
                why = "is used twice" if link.name in seen else "is reserved"
                raise chk.fail(f"links[{i}].name", f"joint name {link.name!r} {why}")
            seen.add(link.name)
        _check_rocking(chk, obj)
        for cname, values in obj.configurations.items():
            if len(values) != len(obj.joints):
                raise chk.fail(
                    f"configurations.{cname}",
                    f"needs {len(obj.joints)} values (one per link), got {len(values)}",
                )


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
    reserved = {"pitch_s", "roll_s", "pitch_u", "roll_u"}
    where = "links" if spec.arm is None else "arm.joints"
    for i, joint in enumerate(spec.joints):
        if joint.name in reserved:
            raise chk.fail(f"{where}[{i}].name", f"joint name {joint.name!r} is reserved")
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
    """The isolator with these mounts and its heave-equivalent stiffness and damping."""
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


# --------------------------------------------------------------------------- loading

_TOP_KEYS = (
    "name",
    "description",
    "gravity",
    "platform",
    "isolator",
    "links",
    "configurations",
    "arm",
)
_PLATFORM_KEYS = ("mass", "inertia", "height", "mount", "motion", "wheels", "size")
_WHEEL_KEYS = ("xyz",)
_ISO_MOUNT_KEYS = ("xyz", "stiffness", "damping", "damping_ratio")
_MOUNT_KEYS = ("xyz", "rpy")
_ISOLATOR_KEYS = (
    "unsprung_mass",
    "unsprung_inertia",
    "stiffness",
    "damping",
    "damping_ratio",
    "tyre_stiffness",
    "tyre_damping",
    "mounts",
)
_LINK_KEYS = (
    "name",
    "joint",
    "theta",
    "d",
    "a",
    "alpha",
    "mass",
    "com",
    "inertia",
    "stiffness",
    "damping",
    "damping_ratio",
    "range",
)


def resolve_model_path(name_or_path: str | Path) -> Path:
    """The file of a built-in model name, or the path itself if it exists.

    Raises:
        ModelNotFoundError: neither a built-in name nor an existing file.
    """
    text = str(name_or_path)
    builtin = BUILTIN_DIR / f"{text}.toml"
    if "/" not in text and "\\" not in text and not text.endswith(".toml") and builtin.is_file():
        return builtin
    path = Path(text)
    if path.is_file():
        return path
    if path.is_dir():
        raise ModelNotFoundError("is a directory, not a model file", file=text)
    raise ModelNotFoundError(
        f"no such model file, and not a built-in model (built-in: {', '.join(builtin_models())})",
        file=text,
    )


def load_model(name_or_path: str | Path = "paper") -> ModelSpec:
    """Read and validate a model file.

    Args:
        name_or_path: A built-in model name (``"paper"``) or a path to a TOML file.

    Returns:
        The validated model.

    Raises:
        ModelNotFoundError: no such file or built-in model.
        SpecError: the file is not valid TOML or not a valid model (names file and field).
    """
    path = resolve_model_path(name_or_path)
    shown = str(name_or_path) if path.parent == BUILTIN_DIR else str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ModelNotFoundError(f"cannot read: {exc.strerror}", file=shown) from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise SpecError("not UTF-8 text", file=shown) from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"invalid TOML: {exc}", file=shown) from None
    default_name = path.stem
    return parse_model(data, source=shown, default_name=default_name, base_dir=path.parent)


def parse_model(
    data: Mapping[str, Any],
    *,
    source: str | None = None,
    default_name: str = "model",
    base_dir: Path | None = None,
) -> ModelSpec:
    """Build a validated :class:`ModelSpec` from a parsed TOML document.

    Args:
        data: The document (as from ``tomllib``).
        source: File name for error messages.
        default_name: Name when the document gives none.
    """
    chk = Checker(source)
    chk.table(data, "(top level)")
    chk.keys(data, "", _TOP_KEYS)
    name = chk.string(data, "name", "", default=default_name)
    description = chk.string(data, "description", "", default="")
    gravity = chk.number(data, "gravity", "", default=9.81, nonnegative=True, maximum=1e3)

    if "platform" not in data:
        raise chk.fail("platform", "missing (required table)")
    ptab = chk.table(data["platform"], "platform")
    chk.keys(ptab, "platform", _PLATFORM_KEYS)
    mount_xyz: tuple[float, ...] = (0.0, 0.0, 0.0)
    mount_rpy: tuple[float, ...] = (0.0, 0.0, 0.0)
    if "mount" in ptab:
        mtab = chk.table(ptab["mount"], "platform.mount")
        chk.keys(mtab, "platform.mount", _MOUNT_KEYS)
        mount_xyz = chk.vector(mtab, "xyz", "platform.mount", (3,), default=mount_xyz)
        mount_rpy = chk.vector(mtab, "rpy", "platform.mount", (3,), default=mount_rpy)
    pmass = chk.number(ptab, "mass", "platform", positive=True)
    pinertia = chk.vector(ptab, "inertia", "platform", (3, 6))
    pinertia = check_inertia(pinertia, file=source, fieldname="platform.inertia")
    platform = _build(
        chk,
        "platform",
        Platform,
        mass=pmass,
        inertia=pinertia,
        height=chk.number(ptab, "height", "platform"),
        mount_xyz=mount_xyz,
        mount_rpy=mount_rpy,
        motion=chk.string(ptab, "motion", "platform", default="heave", choices=MOTIONS),
        wheels=_read_wheels(chk, ptab),
        size=chk.vector(ptab, "size", "platform", (3,), default=None),
    )

    isolator = None
    if "isolator" in data:
        itab = chk.table(data["isolator"], "isolator")
        chk.keys(itab, "isolator", _ISOLATOR_KEYS)
        uinertia = chk.vector(itab, "unsprung_inertia", "isolator", (3, 6))
        uinertia = check_inertia(uinertia, file=source, fieldname="isolator.unsprung_inertia")
        mounts = _read_mounts(chk, itab)
        if mounts:
            for key in ("stiffness", "damping", "damping_ratio"):
                if key in itab:
                    raise chk.fail(
                        f"isolator.{key}",
                        "give either the one-mount shorthand (stiffness, damping) "
                        "or [[isolator.mounts]], not both",
                    )
            k_sum, damping, ratio = _mount_summary(mounts)
            itab = {**itab, "stiffness": k_sum}
        else:
            damping, ratio = _read_damping(chk, itab, "isolator")
        tyre_k = None
        if "tyre_stiffness" in itab:
            tyre_k = chk.number(itab, "tyre_stiffness", "isolator", positive=True, maximum=1e15)
        elif "tyre_damping" in itab:
            raise chk.fail("isolator.tyre_damping", "given without tyre_stiffness")
        isolator = _build(
            chk,
            "isolator",
            Isolator,
            unsprung_mass=chk.number(itab, "unsprung_mass", "isolator", positive=True),
            unsprung_inertia=uinertia,
            stiffness=chk.number(itab, "stiffness", "isolator", positive=True, maximum=1e15),
            damping=damping,
            damping_ratio=ratio,
            tyre_stiffness=tyre_k,
            tyre_damping=chk.number(
                itab, "tyre_damping", "isolator", default=0.0, nonnegative=True, maximum=1e15
            ),
            mounts=mounts,
        )

    arm = None
    if "arm" in data:  # a URDF arm (platvib.model.arm) instead of D-H rows
        if "links" in data:
            raise chk.fail("arm", "give [arm] (a URDF arm) or [[links]] (D-H rows), not both")
        from platvib.model.arm import parse_arm_table

        arm = parse_arm_table(data["arm"], source=source, base_dir=base_dir, chk=chk)
    elif "links" not in data:
        raise chk.fail("links", "missing: the arm needs at least one [[links]] row")
    raw_links = data["links"] if arm is None else []
    if not isinstance(raw_links, list) or not all(isinstance(x, Mapping) for x in raw_links):
        raise chk.fail("links", "must be an array of tables ([[links]])")
    if not raw_links and arm is None:
        raise chk.fail("links", "the arm needs at least one [[links]] row")
    if len(raw_links) > MAX_LINKS:
        raise chk.fail("links", f"{len(raw_links)} links exceed the cap of {MAX_LINKS}")
    links = []
    for i, ltab in enumerate(raw_links):
        pre = f"links[{i}]"
        chk.keys(ltab, pre, _LINK_KEYS)
        joint = chk.string(ltab, "joint", pre, default="revolute", choices=JOINT_TYPES)
        default_name = f"theta{i + 1}" if joint == "revolute" else f"d{i + 1}"
        lname = chk.string(ltab, "name", pre, default=default_name)
        if not lname.isidentifier():
            raise chk.fail(
                f"{pre}.name", f"must be an identifier (letters, digits, _), got {lname!r}"
            )
        inertia = check_inertia(
            chk.vector(ltab, "inertia", pre, (3, 6)), file=source, fieldname=f"{pre}.inertia"
        )
        damping, ratio = _read_damping(chk, ltab, pre)
        rng = None
        if "range" in ltab:
            rng = chk.vector(ltab, "range", pre, (2,))
            if not rng[0] < rng[1]:
                raise chk.fail(
                    f"{pre}.range", f"must be [low, high] with low < high, got {list(rng)}"
                )
        links.append(
            _build(
                chk,
                pre,
                Link,
                name=lname,
                joint=joint,
                theta=chk.number(ltab, "theta", pre, default=0.0),
                d=chk.number(ltab, "d", pre, default=0.0),
                a=chk.number(ltab, "a", pre, default=0.0),
                alpha=chk.number(ltab, "alpha", pre, default=0.0),
                mass=chk.number(ltab, "mass", pre, positive=True),
                com=chk.vector(ltab, "com", pre, (3,)),
                inertia=inertia,
                stiffness=chk.number(ltab, "stiffness", pre, positive=True, maximum=1e15),
                damping=damping,
                damping_ratio=ratio,
                range=rng,
            )
        )

    configurations: dict[str, tuple[float, ...]] = {}
    if "configurations" in data:
        ctab = chk.table(data["configurations"], "configurations")
        for cname in ctab:
            n_joints = len(links) if arm is None else len(arm.joints)
            configurations[cname] = chk.vector(ctab, cname, "configurations", (n_joints,))

    return _build(
        chk,
        "",
        ModelSpec,
        name=name,
        description=description,
        gravity=gravity,
        platform=platform,
        isolator=isolator,
        links=tuple(links),
        configurations=configurations,
        source=source,
        arm=arm,
    )


def _array_of_tables(chk: Checker, tbl: Mapping[str, Any], key: str, where: str) -> list:
    raw = tbl.get(key, [])
    if not isinstance(raw, list) or not all(isinstance(x, Mapping) for x in raw):
        raise chk.fail(where, f"must be an array of tables ([[{where}]])")
    if len(raw) > MAX_LINKS:
        raise chk.fail(where, f"{len(raw)} entries exceed the cap of {MAX_LINKS}")
    return raw


def _read_wheels(chk: Checker, ptab: Mapping[str, Any]) -> tuple[Wheel, ...]:
    wheels = []
    for i, wtab in enumerate(_array_of_tables(chk, ptab, "wheels", "platform.wheels")):
        pre = f"platform.wheels[{i}]"
        chk.keys(wtab, pre, _WHEEL_KEYS)
        wheels.append(_build(chk, pre, Wheel, xyz=chk.vector(wtab, "xyz", pre, (3,))))
    return tuple(wheels)


def _read_mounts(chk: Checker, itab: Mapping[str, Any]) -> tuple[Mount, ...]:
    mounts = []
    for i, mtab in enumerate(_array_of_tables(chk, itab, "mounts", "isolator.mounts")):
        pre = f"isolator.mounts[{i}]"
        chk.keys(mtab, pre, _ISO_MOUNT_KEYS)
        damping, ratio = _read_damping(chk, mtab, pre)
        mounts.append(
            _build(
                chk,
                pre,
                Mount,
                xyz=chk.vector(mtab, "xyz", pre, (3,)),
                stiffness=chk.number(mtab, "stiffness", pre, positive=True, maximum=1e15),
                damping=damping,
                damping_ratio=ratio,
            )
        )
    if mounts:
        try:
            _mount_summary(mounts)
        except SpecError as exc:
            raise chk.fail("isolator.mounts", exc.message) from None
    return tuple(mounts)


def _read_damping(
    chk: Checker, tbl: Mapping[str, Any], prefix: str
) -> tuple[float | None, float | None]:
    if "damping" in tbl and "damping_ratio" in tbl:
        raise chk.fail(f"{prefix}.damping", "give either damping or damping_ratio, not both")
    if "damping" in tbl:
        return chk.number(tbl, "damping", prefix, nonnegative=True, maximum=1e15), None
    if "damping_ratio" in tbl:
        return None, chk.number(tbl, "damping_ratio", prefix, nonnegative=True, maximum=100.0)
    raise chk.fail(f"{prefix}.damping_ratio", "missing: give damping or damping_ratio")


def _build(chk: Checker, prefix: str, cls: type, **kwargs: Any) -> Any:
    """Construct a dataclass, re-raising its own validation error with the file and field path."""
    try:
        return cls(**kwargs)
    except SpecError as exc:
        fieldname = f"{prefix}.{exc.field}" if prefix and exc.field else (exc.field or prefix)
        raise SpecError(exc.message, file=chk.file, field=fieldname) from None
