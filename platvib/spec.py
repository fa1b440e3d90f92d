"""Model files: the frozen, validated description of a platform + isolator + arm.

A model file is TOML (``../shared/design.md`` fixes the field names). Everything
is checked here, before Pinocchio sees it: Pinocchio does not validate inertia,
and urdfdom silently loads a zero mass for an inertial it cannot parse. Each
error names the file, the field (e.g. ``links[3].inertia``) and the problem.

Example:
    >>> from platvib.spec import load_model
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

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Largest number of arm links a model may have (Pinocchio crashes on thousands).
MAX_LINKS = 64
#: Directory of the built-in model files shipped inside the package.
BUILTIN_DIR = Path(__file__).parent / "models"

JOINT_TYPES = ("revolute", "prismatic")
_MAX_ABS = 1e6  # geometric values beyond this many metres or kilograms are absurd


def builtin_models() -> list[str]:
    """Names of the built-in model files."""
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


# --------------------------------------------------------------------------- helpers


class _Checker:
    """Reads values out of a parsed TOML table, raising SpecError with the field path."""

    def __init__(self, file: str | None):
        self.file = file

    def fail(self, fieldname: str, message: str) -> SpecError:
        return SpecError(message, file=self.file, field=fieldname)

    def table(self, value: Any, fieldname: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(fieldname, f"must be a table, got {_typename(value)}")
        return value

    def keys(self, tbl: Mapping[str, Any], prefix: str, allowed: Sequence[str]) -> None:
        for key in tbl:
            if key not in allowed:
                where = f"{prefix}.{key}" if prefix else key
                raise self.fail(where, f"unknown key (valid keys: {', '.join(sorted(allowed))})")

    def number(
        self,
        tbl: Mapping[str, Any],
        key: str,
        prefix: str,
        *,
        default: Any = dataclasses.MISSING,
        positive: bool = False,
        nonnegative: bool = False,
        maximum: float = _MAX_ABS,
    ) -> float:
        fieldname = f"{prefix}.{key}" if prefix else key
        if key not in tbl:
            if default is dataclasses.MISSING:
                raise self.fail(fieldname, "missing (required)")
            return default
        return self.value(
            tbl[key], fieldname, positive=positive, nonnegative=nonnegative, maximum=maximum
        )

    def value(
        self,
        raw: Any,
        fieldname: str,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        maximum: float = _MAX_ABS,
    ) -> float:
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise self.fail(fieldname, f"must be a number, got {_typename(raw)} {raw!r}")
        x = float(raw)
        if not math.isfinite(x):
            raise self.fail(fieldname, f"must be finite, got {x}")
        if positive and not x > 0:
            raise self.fail(fieldname, f"must be > 0, got {x:g}")
        if nonnegative and x < 0:
            raise self.fail(fieldname, f"must be >= 0, got {x:g}")
        if abs(x) > maximum:
            raise self.fail(fieldname, f"must be at most {maximum:g} in magnitude, got {x:g}")
        return x

    def vector(
        self,
        tbl: Mapping[str, Any],
        key: str,
        prefix: str,
        lengths: Sequence[int],
        *,
        default: Any = dataclasses.MISSING,
    ) -> tuple[float, ...]:
        fieldname = f"{prefix}.{key}" if prefix else key
        if key not in tbl:
            if default is dataclasses.MISSING:
                raise self.fail(fieldname, "missing (required)")
            return default
        raw = tbl[key]
        if not isinstance(raw, list):
            raise self.fail(fieldname, f"must be an array of numbers, got {_typename(raw)}")
        if len(raw) not in lengths:
            want = " or ".join(str(n) for n in lengths)
            raise self.fail(fieldname, f"must have {want} elements, got {len(raw)}")
        return tuple(self.value(v, f"{fieldname}[{i}]") for i, v in enumerate(raw))

    def string(
        self,
        tbl: Mapping[str, Any],
        key: str,
        prefix: str,
        *,
        default: Any = dataclasses.MISSING,
        choices: Sequence[str] | None = None,
    ) -> str:
        fieldname = f"{prefix}.{key}" if prefix else key
        if key not in tbl:
            if default is dataclasses.MISSING:
                raise self.fail(fieldname, "missing (required)")
            return default
        raw = tbl[key]
        if not isinstance(raw, str):
            raise self.fail(fieldname, f"must be a string, got {_typename(raw)}")
        if choices is not None and raw not in choices:
            raise self.fail(fieldname, f"must be one of {', '.join(choices)}, got {raw!r}")
        return raw


def _typename(value: Any) -> str:
    return {
        dict: "table",
        list: "array",
        str: "string",
        bool: "boolean",
        int: "integer",
        float: "number",
    }.get(type(value), type(value).__name__)


def inertia_matrix(values: Sequence[float]) -> tuple[tuple[float, float, float], ...]:
    """The 3x3 inertia tensor from 3 principal or 6 (ixx iyy izz ixy ixz iyz) values [kg m^2]."""
    if len(values) == 3:
        ixx, iyy, izz = values
        ixy = ixz = iyz = 0.0
    else:
        ixx, iyy, izz, ixy, ixz, iyz = values
    return ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))


def check_inertia(
    values: Sequence[float], *, file: str | None, fieldname: str, rel_tol: float = 1e-9
) -> tuple[float, ...]:
    """Check a rigid-body inertia tensor: positive definite, triangle inequality.

    Args:
        values: 3 principal or 6 (ixx iyy izz ixy ixz iyz) moments [kg m^2].
        file: File name for the error message.
        fieldname: Field name for the error message.
        rel_tol: Relative slack on the triangle inequality (for thin rods and discs).

    Returns:
        The 6 values ixx, iyy, izz, ixy, ixz, iyz.

    Raises:
        SpecError: if the tensor is not that of a physical body.
    """
    import numpy as np

    tensor = np.array(inertia_matrix(values), dtype=float)
    eig = np.linalg.eigvalsh(tensor)
    scale = max(float(np.max(np.abs(eig))), 1e-300)
    if eig[0] <= 1e-12 * scale or eig[0] <= 0:
        raise SpecError(
            f"inertia is not positive definite (principal moments {', '.join(f'{e:.6g}' for e in eig)})",
            file=file,
            field=fieldname,
        )
    a, b, c = eig
    if a + b < c * (1 - rel_tol):
        raise SpecError(
            f"principal moments {a:.6g}, {b:.6g}, {c:.6g} violate the triangle inequality "
            f"({a:.6g} + {b:.6g} < {c:.6g}): no rigid body has them",
            file=file,
            field=fieldname,
        )
    full = tuple(float(v) for v in values)
    if len(full) == 3:
        full = full + (0.0, 0.0, 0.0)
    return full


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
    """

    mass: float
    inertia: tuple[float, float, float, float, float, float]
    height: float
    mount_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        _validate_obj(self, "platform")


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
        tyre_damping: Tyre damping [N s/m] (default 0).
    """

    unsprung_mass: float
    unsprung_inertia: tuple[float, float, float, float, float, float]
    stiffness: float
    damping: float | None = None
    damping_ratio: float | None = None
    tyre_stiffness: float | None = None
    tyre_damping: float = 0.0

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
    """

    name: str
    description: str
    gravity: float
    platform: Platform
    isolator: Isolator | None
    links: tuple[Link, ...]
    configurations: Mapping[str, tuple[float, ...]] = field(default_factory=dict, hash=False)
    source: str | None = field(default=None, compare=False)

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
        return self.links

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the arm joints, in chain order."""
        return tuple(j.name for j in self.joints)

    def platform_dof_names(self) -> tuple[str, ...]:
        """Names of the platform DOFs in chain order (``z_u``, ``z_s``)."""
        return ("z_u", "z_s") if self.isolator is not None else ("z_s",)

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
        inp = self.input_dof()
        return tuple(n for n in self.dof_names() if n != inp)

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
        return dataclasses.replace(self, isolator=dataclasses.replace(self.isolator, **changes))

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
                    f"needs {n} values (one per joint: {', '.join(self.joint_names)}), got {len(values)}",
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
    chk = _Checker(getattr(obj, "source", None))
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
        chk.value(obj.stiffness, "stiffness", positive=True, maximum=1e15)
        _check_damping(chk, obj.damping, obj.damping_ratio, "")
        if obj.range is not None:
            lo, hi = obj.range
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise chk.fail(
                    "range", f"must be [low, high] with low < high, got {list(obj.range)}"
                )
        if not isinstance(obj.name, str) or not obj.name.isidentifier():
            raise chk.fail("name", f"must be an identifier (letters, digits, _), got {obj.name!r}")
    elif kind == "platform":
        chk.value(obj.mass, "mass", positive=True)
        check_inertia(obj.inertia, file=None, fieldname="inertia")
        chk.value(obj.height, "height")
    elif kind == "isolator":
        chk.value(obj.unsprung_mass, "unsprung_mass", positive=True)
        check_inertia(obj.unsprung_inertia, file=None, fieldname="unsprung_inertia")
        chk.value(obj.stiffness, "stiffness", positive=True, maximum=1e15)
        _check_damping(chk, obj.damping, obj.damping_ratio, "")
        if obj.tyre_stiffness is not None:
            chk.value(obj.tyre_stiffness, "tyre_stiffness", positive=True, maximum=1e15)
        chk.value(obj.tyre_damping, "tyre_damping", nonnegative=True, maximum=1e15)
    elif kind == "model":
        chk.value(obj.gravity, "gravity", nonnegative=True, maximum=1e3)
        if not obj.links:
            raise chk.fail("links", "the arm needs at least one [[links]] row")
        if len(obj.links) > MAX_LINKS:
            raise chk.fail("links", f"{len(obj.links)} links exceed the cap of {MAX_LINKS}")
        seen: set[str] = set()
        reserved = {"z_u", "z_s", "z_g", "ee_x", "ee_y", "ee_z"}
        for i, link in enumerate(obj.links):
            if link.name in seen or link.name in reserved:
                why = "is used twice" if link.name in seen else "is reserved"
                raise chk.fail(f"links[{i}].name", f"joint name {link.name!r} {why}")
            seen.add(link.name)
        for cname, values in obj.configurations.items():
            if len(values) != len(obj.links):
                raise chk.fail(
                    f"configurations.{cname}",
                    f"needs {len(obj.links)} values (one per link), got {len(values)}",
                )


def _check_damping(chk: _Checker, damping: float | None, ratio: float | None, prefix: str) -> None:
    pre = f"{prefix}." if prefix else ""
    if damping is not None and ratio is not None:
        raise chk.fail(f"{pre}damping", "give either damping or damping_ratio, not both")
    if damping is None and ratio is None:
        raise chk.fail(f"{pre}damping_ratio", "missing: give damping or damping_ratio")
    if damping is not None:
        chk.value(damping, f"{pre}damping", nonnegative=True, maximum=1e15)
    if ratio is not None:
        chk.value(ratio, f"{pre}damping_ratio", nonnegative=True, maximum=100.0)


# --------------------------------------------------------------------------- loading

_TOP_KEYS = ("name", "description", "gravity", "platform", "isolator", "links", "configurations")
_PLATFORM_KEYS = ("mass", "inertia", "height", "mount")
_MOUNT_KEYS = ("xyz", "rpy")
_ISOLATOR_KEYS = (
    "unsprung_mass",
    "unsprung_inertia",
    "stiffness",
    "damping",
    "damping_ratio",
    "tyre_stiffness",
    "tyre_damping",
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
    return parse_model(data, source=shown, default_name=default_name)


def parse_model(
    data: Mapping[str, Any], *, source: str | None = None, default_name: str = "model"
) -> ModelSpec:
    """Build a validated :class:`ModelSpec` from a parsed TOML document.

    Args:
        data: The document (as from ``tomllib``).
        source: File name for error messages.
        default_name: Name when the document gives none.
    """
    chk = _Checker(source)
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
    )

    isolator = None
    if "isolator" in data:
        itab = chk.table(data["isolator"], "isolator")
        chk.keys(itab, "isolator", _ISOLATOR_KEYS)
        uinertia = chk.vector(itab, "unsprung_inertia", "isolator", (3, 6))
        uinertia = check_inertia(uinertia, file=source, fieldname="isolator.unsprung_inertia")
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
        )

    if "links" not in data:
        raise chk.fail("links", "missing: the arm needs at least one [[links]] row")
    raw_links = data["links"]
    if not isinstance(raw_links, list) or not all(isinstance(x, Mapping) for x in raw_links):
        raise chk.fail("links", "must be an array of tables ([[links]])")
    if not raw_links:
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
            configurations[cname] = chk.vector(ctab, cname, "configurations", (len(links),))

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
    )


def _read_damping(
    chk: _Checker, tbl: Mapping[str, Any], prefix: str
) -> tuple[float | None, float | None]:
    if "damping" in tbl and "damping_ratio" in tbl:
        raise chk.fail(f"{prefix}.damping", "give either damping or damping_ratio, not both")
    if "damping" in tbl:
        return chk.number(tbl, "damping", prefix, nonnegative=True, maximum=1e15), None
    if "damping_ratio" in tbl:
        return None, chk.number(tbl, "damping_ratio", prefix, nonnegative=True, maximum=100.0)
    raise chk.fail(f"{prefix}.damping_ratio", "missing: give damping or damping_ratio")


def _build(chk: _Checker, prefix: str, cls: type, **kwargs: Any) -> Any:
    """Construct a dataclass, re-raising its own validation error with the file and field path."""
    try:
        return cls(**kwargs)
    except SpecError as exc:
        fieldname = f"{prefix}.{exc.field}" if prefix and exc.field else (exc.field or prefix)
        raise SpecError(exc.message, file=chk.file, field=fieldname) from None
