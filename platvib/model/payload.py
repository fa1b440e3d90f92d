"""A payload carried at the tool: the ``[payload]`` table and its merge into the last link.

The payload's mass, centre of mass and inertia (about its CoM) are given in the tool frame
(the last D-H frame, or the URDF arm's tip link frame). :func:`merge` adds them to the
inertia of the body that carries the tool (the last D-H link, or the tip link of a URDF arm)
with the parallel-axis theorem, before any URDF is generated, so that every analysis (the
Pinocchio model, the batch engine, the damping rule) sees the loaded arm.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from platvib.model.checks import Checker, check_inertia, inertia_matrix
from platvib.model.dh import rpy_matrix

__all__ = [
    "PAYLOAD_KEYS",
    "Payload",
    "describe",
    "merge",
    "point_payload",
    "read_payload",
    "unmerge",
]

#: Keys of the ``[payload]`` table.
PAYLOAD_KEYS = ("mass", "com", "inertia")


@dataclass(frozen=True)
class Payload:
    """A rigid payload at the tool.

    Attributes:
        mass: [kg], at least 0.
        com: Centre of mass in the tool frame [m].
        inertia: ixx, iyy, izz, ixy, ixz, iyz about the CoM, tool-frame axes [kg m^2]
            (all zero: a point mass).
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6

    def __post_init__(self) -> None:
        chk = Checker(None)
        chk.value(self.mass, "payload.mass", nonnegative=True, maximum=1e5)
        if len(self.com) != 3:
            raise chk.fail("payload.com", "must have 3 elements [m]")
        for i, v in enumerate(self.com):
            chk.value(v, f"payload.com[{i}]")
        if len(self.inertia) not in (3, 6):
            raise chk.fail("payload.inertia", "must have 3 or 6 elements [kg m^2]")
        for i, v in enumerate(self.inertia):
            chk.value(v, f"payload.inertia[{i}]")
        full = tuple(float(v) for v in self.inertia) + (0.0,) * (6 - len(self.inertia))
        if any(full):
            full = check_inertia(full, file=None, fieldname="payload.inertia")
        object.__setattr__(self, "inertia", full)
        object.__setattr__(self, "com", tuple(float(v) for v in self.com))
        object.__setattr__(self, "mass", float(self.mass))


def read_payload(chk: Checker, raw: Any) -> Payload:
    """The ``[payload]`` table of a model file (validated field by field).

    Args:
        chk: The file's checker.
        raw: The parsed table.
    """
    tab = chk.table(raw, "payload")
    chk.keys(tab, "payload", PAYLOAD_KEYS)
    mass = chk.number(tab, "mass", "payload", nonnegative=True, maximum=1e5)
    com = chk.vector(tab, "com", "payload", (3,), default=(0.0, 0.0, 0.0))
    inertia = chk.vector(tab, "inertia", "payload", (3, 6), default=(0.0,) * 6)
    if any(inertia):
        inertia = check_inertia(inertia, file=chk.file, fieldname="payload.inertia")
    return Payload(mass=mass, com=tuple(com), inertia=tuple(inertia))


def _combine(
    m1: float, c1: np.ndarray, i1: np.ndarray, m2: float, c2: np.ndarray, i2: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, CoM and inertia about the CoM of two bodies in one frame (parallel axes)."""
    mass = m1 + m2
    com = (m1 * c1 + m2 * c2) / mass
    total = np.zeros((3, 3))
    for m, c, i in ((m1, c1, i1), (m2, c2, i2)):
        d = c - com
        total += i + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, total


def _six(tensor: np.ndarray) -> tuple[float, ...]:
    return tuple(
        float(v)
        for v in (
            tensor[0, 0],
            tensor[1, 1],
            tensor[2, 2],
            tensor[0, 1],
            tensor[0, 2],
            tensor[1, 2],
        )
    )


def merge(spec: Any, payload: Payload) -> Any:
    """The spec with the payload merged into the body that carries the tool.

    Args:
        spec: A :class:`~platvib.model.modelspec.ModelSpec` without a payload merged.
        payload: The payload.

    Returns:
        The loaded spec (same joints, names and configurations).
    """
    c2 = np.array(payload.com)
    i2 = np.array(inertia_matrix(payload.inertia), dtype=float)
    if spec.arm is None:
        last = spec.links[-1]
        mass, com, tensor = _combine(
            last.mass,
            np.array(last.com),
            np.array(inertia_matrix(last.inertia), dtype=float),
            payload.mass,
            c2,
            i2,
        )
        loaded = dataclasses.replace(
            last, mass=mass, com=tuple(float(v) for v in com), inertia=_six(tensor)
        )
        return dataclasses.replace(
            spec, links=spec.links[:-1] + (loaded,), payload=payload, payload_carrier=last
        )
    arm = spec.arm
    links = list(arm.links)
    for k, link in enumerate(links):
        if link.name != arm.tip_link:
            continue
        rot = rpy_matrix(*link.com_rpy)
        i1 = rot @ np.array(inertia_matrix(link.inertia), dtype=float) @ rot.T
        mass, com, tensor = _combine(link.mass, np.array(link.com_xyz), i1, payload.mass, c2, i2)
        links[k] = dataclasses.replace(
            link,
            mass=mass,
            com_xyz=tuple(float(v) for v in com),
            com_rpy=(0.0, 0.0, 0.0),
            inertia=_six(tensor),
            has_inertial=True,
        )
        return dataclasses.replace(
            spec,
            arm=dataclasses.replace(arm, links=tuple(links)),
            payload=payload,
            payload_carrier=link,
        )
    raise RuntimeError(f"internal: tip link {arm.tip_link!r} not among the arm's links")


def unmerge(spec: Any) -> Any:
    """The spec with its carrying link's inertia as before :func:`merge` (payload None).

    Only the inertial data is restored: stiffness or damping changed since stay.

    Args:
        spec: A spec with a payload merged.
    """
    carrier = spec.payload_carrier
    if spec.arm is None:
        last = dataclasses.replace(
            spec.links[-1], mass=carrier.mass, com=carrier.com, inertia=carrier.inertia
        )
        return dataclasses.replace(
            spec, links=spec.links[:-1] + (last,), payload=None, payload_carrier=None
        )
    links = tuple(carrier if lk.name == carrier.name else lk for lk in spec.arm.links)
    arm = dataclasses.replace(spec.arm, links=links)
    return dataclasses.replace(spec, arm=arm, payload=None, payload_carrier=None)


def point_payload(mass: float, base: Payload | None = None) -> Payload:
    """A payload of ``mass`` [kg]: the CoM and inertia of ``base`` scaled to it, or a point
    mass at the tool point (``--payload KG``).

    Args:
        mass: Payload mass [kg].
        base: The payload whose CoM and (scaled) inertia to keep, or None.
    """
    if base is None or base.mass == 0:
        return Payload(mass=mass)
    scale = mass / base.mass
    return Payload(mass=mass, com=base.com, inertia=tuple(scale * v for v in base.inertia))


def describe(payload: Payload | None) -> str:
    """One line for reports: ``2.5 kg at (0, 0, 0.1) m in the tool frame`` or ``none``.

    Args:
        payload: The payload, or None.
    """
    if payload is None or payload.mass == 0:
        return "none"
    com = ", ".join(f"{v:g}" for v in payload.com)
    return f"{payload.mass:g} kg at ({com}) m in the tool frame"
