"""Checks of model-file values: typed reads with the field path in every error, inertia, joints.

:class:`Checker` reads values out of a parsed TOML (or URDF) table and raises
:class:`~platvib.errors.SpecError` naming the file and the field; the model-file parser
(:mod:`platvib.model.spec`) and the URDF arm reader (:mod:`platvib.model.arm`) share it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

from platvib.errors import SpecError

__all__ = [
    "JOINT_TYPES",
    "MAX_LENGTH_M",
    "MAX_LINKS",
    "MIN_MASS_KG",
    "Checker",
    "check_inertia",
    "check_joint_data",
    "inertia_matrix",
]

#: Largest number of arm links a model may have (Pinocchio crashes on thousands).
MAX_LINKS = 64
#: The joint types of a D-H row or URDF arm joint.
JOINT_TYPES = ("revolute", "prismatic")
_MAX_ABS = 1e6  # geometric values beyond this many metres or kilograms are absurd
#: A body lighter than this [kg] is a typo or a unit slip (a mass of 1e-165 kg underflows
#: the modes' checks to NaN); a massless frame is not a body: leave it out.
MIN_MASS_KG = 1e-12
#: A link length, offset or platform dimension over this [m] is a unit slip (mm for m): the
#: arm is then "statically unstable" under its own weight, an answer that hides the cause.
MAX_LENGTH_M = 10.0


def _path(prefix: str, key: str) -> str:
    """The field path of ``key`` in the table at ``prefix`` (empty at top level)."""
    return f"{prefix}.{key}" if prefix else key


class Checker:
    """Reads values out of a parsed TOML table, raising SpecError with the field path."""

    def __init__(self, file: str | None):
        self.file = file

    def fail(self, fieldname: str, message: str) -> SpecError:
        """The error to raise for a field.

        Args:
            fieldname: The field's path (``links[2].inertia``).
            message: What is wrong with it.
        """
        return SpecError(message, file=self.file, field=fieldname)

    def table(self, value: Any, fieldname: str) -> Mapping[str, Any]:
        """A value that must be a TOML table.

        Args:
            value: The parsed value.
            fieldname: The field's path, for the error.
        """
        if not isinstance(value, Mapping):
            raise self.fail(fieldname, f"must be a table, got {_typename(value)}")
        return value

    def keys(self, tbl: Mapping[str, Any], prefix: str, allowed: Sequence[str]) -> None:
        """Refuse unknown keys (a typo must not be ignored).

        Args:
            tbl: The table.
            prefix: The table's path (empty at top level).
            allowed: The valid keys.
        """
        for key in tbl:
            if key not in allowed:
                where = _path(prefix, key)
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
        """A finite number from a table.

        Args:
            tbl: The table.
            key: The key.
            prefix: The table's path (empty at top level).
            default: Returned when the key is absent (default: the key is required).
            positive: Require > 0.
            nonnegative: Require >= 0.
            maximum: Largest magnitude accepted.
        """
        fieldname = _path(prefix, key)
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
        """A finite number (not a boolean).

        Args:
            raw: The parsed value.
            fieldname: The field's path, for the error.
            positive: Require > 0.
            nonnegative: Require >= 0.
            maximum: Largest magnitude accepted.
        """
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

    def mass(self, tbl: Mapping[str, Any], key: str, prefix: str) -> float:
        """A body's mass [kg]: required, finite, from :data:`MIN_MASS_KG` to 1e6 kg.

        Args:
            tbl: The table.
            key: The key.
            prefix: The table's path (empty at top level).
        """
        m = self.number(tbl, key, prefix, positive=True)
        if m < MIN_MASS_KG:
            fieldname = _path(prefix, key)
            raise self.fail(
                fieldname, f"must be at least {MIN_MASS_KG:g} kg (a nanogram), got {m:g}"
            )
        return m

    def length(
        self, tbl: Mapping[str, Any], key: str, prefix: str, *, default: Any = dataclasses.MISSING
    ) -> float:
        """A length or offset [m] of a mobile manipulator: at most :data:`MAX_LENGTH_M`.

        Args:
            tbl: The table.
            key: The key.
            prefix: The table's path (empty at top level).
            default: Returned when the key is absent (default: the key is required).
        """
        x = self.number(tbl, key, prefix, default=default)
        self.lengths((x,), _path(prefix, key))
        return x

    def lengths(self, values: Sequence[float] | None, fieldname: str) -> None:
        """Refuse a length over :data:`MAX_LENGTH_M` (a file in millimetres, most likely).

        Args:
            values: The lengths [m] (None: nothing to check).
            fieldname: The field's path, for the error.
        """
        for i, x in enumerate(values or ()):
            if abs(x) > MAX_LENGTH_M:
                where = fieldname if len(values) == 1 else f"{fieldname}[{i}]"
                raise self.fail(
                    where,
                    f"{x:g} m is not a length on a mobile manipulator (at most {MAX_LENGTH_M:g} "
                    "m): lengths in mm? (a model file is in metres)",
                )

    def vector(
        self,
        tbl: Mapping[str, Any],
        key: str,
        prefix: str,
        lengths: Sequence[int],
        *,
        default: Any = dataclasses.MISSING,
    ) -> tuple[float, ...]:
        """An array of finite numbers of one of the allowed lengths.

        Args:
            tbl: The table.
            key: The key.
            prefix: The table's path (empty at top level).
            lengths: The allowed lengths.
            default: Returned when the key is absent (default: the key is required).
        """
        fieldname = _path(prefix, key)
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
        """A string, optionally one of ``choices``.

        Args:
            tbl: The table.
            key: The key.
            prefix: The table's path (empty at top level).
            default: Returned when the key is absent (default: the key is required).
            choices: The valid values, or None for any string.
        """
        fieldname = _path(prefix, key)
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
    """The 3x3 inertia tensor from 3 principal or 6 (ixx iyy izz ixy ixz iyz) values [kg m^2].

    Args:
        values: 3 principal or 6 (ixx iyy izz ixy ixz iyz) moments [kg m^2].
    """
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
            "inertia is not positive definite (principal moments "
            + ", ".join(f"{e:.6g}" for e in eig)
            + ")",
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


def check_joint_data(chk: Checker, joint: Any) -> None:
    """Check what every arm joint carries: stiffness, damping (one of two forms), range.

    Args:
        chk: The checker of the file being read (names the file in errors).
        joint: A D-H link or URDF arm joint.
    """
    chk.value(joint.stiffness, "stiffness", positive=True, maximum=1e15)
    _check_damping(chk, joint.damping, joint.damping_ratio, "")
    if joint.range is not None:
        lo, hi = joint.range
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise chk.fail("range", f"must be [low, high] with low < high, got {list(joint.range)}")


def _check_damping(chk: Checker, damping: float | None, ratio: float | None, prefix: str) -> None:
    pre = f"{prefix}." if prefix else ""
    if damping is not None and ratio is not None:
        raise chk.fail(f"{pre}damping", "give either damping or damping_ratio, not both")
    if damping is None and ratio is None:
        raise chk.fail(f"{pre}damping_ratio", "missing: give damping or damping_ratio")
    if damping is not None:
        chk.value(damping, f"{pre}damping", nonnegative=True, maximum=1e15)
    if ratio is not None:
        chk.value(ratio, f"{pre}damping_ratio", nonnegative=True, maximum=100.0)
