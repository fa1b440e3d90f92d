"""Real arms from their URDF: safe parsing, validation and the chain to mount on the platform.

A model file may describe its arm by an ``[arm]`` table instead of ``[[links]]``::

    [arm]
    robot = "ur5"                  # a robot example-robot-data ships, or:
    # urdf = "my_arm.urdf"         # a path (absolute, or relative to the model file)
    base_link = "base_link"        # optional: default the URDF's root
    tip_link = "tool0"             # optional: default the chain's tool frame
    stiffness = 1.0e4              # one value for every joint, or a table by joint name
    damping_ratio = { "*" = 0.1, wrist_3_joint = 0.05 }

The URDF is untrusted input. It is parsed with the standard library's expat with every
DTD, entity and external reference refused, without network and without a recover mode;
mesh files are never opened. Every problem is a :class:`~platvib.errors.SpecError`
naming the file and the element. Data that is legal but suspicious (an inertia too large
for the link's mass and size, a centre of mass far from the link) gives warnings (a
tuple on the arm, also issued as :class:`ArmDataWarning`), not errors.

The moving chain is the path of joints from ``base_link`` to ``tip_link``. Everything
else in the subtree of ``base_link`` is carried rigidly: fixed joints stay fixed (their
links' inertia is merged into the body they hang off, by Pinocchio as for the URDF
alone), and movable joints off the chain or past the tip (a gripper's fingers) are
locked at 0 (or at the nearer limit when 0 is outside it). A mimic joint on the chain
is refused. Continuous joints become revolute joints (one coordinate, an angle).

Example:
    >>> from platvib.model.arm import parse_urdf
    >>> tree = parse_urdf(b'<robot name="r"><link name="a"/></robot>', source="r.urdf")
    >>> tree.root
    'a'
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from platvib.errors import SpecError
from platvib.model.checks import JOINT_TYPES, MAX_LINKS, check_inertia
from platvib.model.names import reserved_reason

#: Largest URDF file read [bytes].
MAX_FILE_BYTES = 16 * 1024 * 1024
#: Largest number of links in a URDF file (the moving chain is capped at ``spec.MAX_LINKS``).
MAX_URDF_LINKS = 1024
#: Longest attribute value [characters] (names, numbers, mesh paths).
MAX_ATTRIBUTE = 4096
#: Most XML elements in a file, and deepest nesting.
MAX_ELEMENTS = 200_000
MAX_DEPTH = 32
_MAX_LENGTH = 1e3  # m: no robot is a kilometre long
_MAX_MASS = 1e5  # kg

#: The arms platvib ships a model file for, with their example-robot-data name and default
#: base and tip links (the tool frame of the vendor's description).
SHIPPED_ARMS: dict[str, dict[str, str]] = {
    "ur3": {"tip_link": "tool0"},
    "ur5": {"tip_link": "tool0"},
    "ur10": {"tip_link": "tool0"},
    "panda": {"tip_link": "panda_hand_tcp"},
    "kinova": {"tip_link": "j2s6s200_end_effector"},
    "xarm7": {"tip_link": "link_eef"},
    "z1": {"tip_link": "gripperStator"},
    "so101": {"tip_link": "gripper_frame_link"},
}
# example-robot-data 5.0 maps "ur3" to the UR5 loader (ROBOTS["ur3"] = UR5Loader): use the
# UR3 loader class itself for that name.
_LOADER_OVERRIDES = {"ur3": "UR3Loader"}

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d{1,3})?\Z")
_JOINT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]{0,127}\Z")
_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


class ArmDataWarning(UserWarning):
    """Legal but suspicious data in an arm's URDF (e.g. an implausible inertia)."""


# --------------------------------------------------------------------------- parsed URDF


@dataclass(frozen=True)
class UrdfLink:
    """A URDF link as platvib needs it.

    Attributes:
        name: Link name.
        mass: Mass [kg] (0 for a link without ``<inertial>``).
        com_xyz: Origin of the inertial frame in the link frame [m].
        com_rpy: Its orientation, roll-pitch-yaw [rad].
        inertia: ixx, iyy, izz, ixy, ixz, iyz about the CoM, inertial-frame axes [kg m^2].
        has_inertial: Whether the file gives an ``<inertial>``.
        geometry_points: Points of the link's primitive shapes (box corners, cylinder and
            sphere extremes) in the link frame [m]; meshes give none (they are never read).
    """

    name: str
    mass: float = 0.0
    com_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    com_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6
    has_inertial: bool = False
    geometry_points: tuple[tuple[float, float, float], ...] = ()


@dataclass(frozen=True)
class UrdfJoint:
    """A URDF joint as platvib needs it.

    Attributes:
        name: Joint name.
        type: ``revolute``, ``continuous``, ``prismatic`` or ``fixed``.
        parent: Parent link name.
        child: Child link name.
        xyz: Origin translation in the parent link frame [m].
        rpy: Origin roll-pitch-yaw [rad].
        axis: Unit joint axis in the joint frame.
        lower: Lower limit [rad or m], or None.
        upper: Upper limit [rad or m], or None.
        effort: Effort limit [N m or N], or None.
        mimic: Name of the joint this one mimics, or None.
    """

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    lower: float | None = None
    upper: float | None = None
    effort: float | None = None
    mimic: str | None = None


@dataclass(frozen=True)
class UrdfTree:
    """A validated kinematic tree: one root, every link reached once, no loops.

    Attributes:
        name: The robot's name.
        links: Links by name (file order).
        joints: Joints (file order).
        root: Name of the root link.
        source: File name for messages.
    """

    name: str
    links: tuple[UrdfLink, ...]
    joints: tuple[UrdfJoint, ...]
    root: str
    source: str | None = field(default=None, compare=False)

    def link(self, name: str) -> UrdfLink:
        """The link called ``name``."""
        return {lk.name: lk for lk in self.links}[name]

    def parent_joint(self, link: str) -> UrdfJoint | None:
        """The joint whose child is ``link`` (None for the root)."""
        for j in self.joints:
            if j.child == link:
                return j
        return None

    def children(self, link: str) -> list[UrdfJoint]:
        """Joints whose parent is ``link``, in file order."""
        return [j for j in self.joints if j.parent == link]


# --------------------------------------------------------------------------- XML


class _Element:
    __slots__ = ("tag", "attrs", "children", "line")

    def __init__(self, tag: str, attrs: dict[str, str], line: int):
        self.tag = tag
        self.attrs = attrs
        self.children: list[_Element] = []
        self.line = line

    def find(self, tag: str) -> _Element | None:
        for c in self.children:
            if c.tag == tag:
                return c
        return None

    def findall(self, tag: str) -> list[_Element]:
        return [c for c in self.children if c.tag == tag]


class _Refused(Exception):
    pass


def _parse_xml(data: bytes, source: str | None) -> _Element:
    """Parse XML with expat, refusing DTDs, entities and external references."""
    from xml.parsers import expat

    parser = expat.ParserCreate()  # no namespace processing: "xacro:macro" is a plain tag
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    stack: list[_Element] = []
    root: list[_Element] = []
    count = [0]

    def refuse(what: str):
        def handler(*_args):
            raise _Refused(f"{what} refused (a URDF needs no DTD, entities or external data)")

        return handler

    def start(tag: str, attrs: dict[str, str]) -> None:
        count[0] += 1
        if count[0] > MAX_ELEMENTS:
            raise _Refused(f"more than {MAX_ELEMENTS} XML elements")
        if len(stack) >= MAX_DEPTH:
            raise _Refused(f"elements nested deeper than {MAX_DEPTH} levels")
        for key, value in attrs.items():
            if len(value) > MAX_ATTRIBUTE:
                raise _Refused(
                    f"attribute {key!r} of <{tag[:40]}> is {len(value)} characters long "
                    f"(limit {MAX_ATTRIBUTE})"
                )
        el = _Element(tag, attrs, parser.CurrentLineNumber)
        if stack:
            stack[-1].children.append(el)
        else:
            root.append(el)
        stack.append(el)

    def end(_tag: str) -> None:
        stack.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.StartDoctypeDeclHandler = refuse("DOCTYPE declaration")
    parser.EntityDeclHandler = refuse("entity declaration")
    parser.UnparsedEntityDeclHandler = refuse("unparsed entity declaration")
    parser.NotationDeclHandler = refuse("notation declaration")
    parser.ExternalEntityRefHandler = refuse("external entity reference")
    parser.SkippedEntityHandler = refuse("entity reference")
    try:
        parser.Parse(data, True)
    except _Refused as exc:
        raise SpecError(f"line {parser.CurrentLineNumber}: {exc}", file=source) from None
    except expat.ExpatError as exc:
        raise SpecError(f"malformed XML: {exc}", file=source) from None
    except (ValueError, RecursionError, MemoryError) as exc:  # pragma: no cover - defensive
        raise SpecError(f"unreadable XML: {exc}", file=source) from None
    if not root:
        raise SpecError("no XML element", file=source)
    return root[0]


# --------------------------------------------------------------------------- values


def _numbers(text: str | None, n: int, *, file: str | None, where: str) -> tuple[float, ...]:
    if text is None:
        raise SpecError("missing", file=file, field=where)
    parts = text.split()
    if len(parts) != n:
        raise SpecError(f"needs {n} numbers, got {text[:80]!r}", file=file, field=where)
    out = []
    for p in parts:
        if not _NUMBER.match(p):
            raise SpecError(
                f"{p[:40]!r} is not a plain decimal number (no units, nan or inf)",
                file=file,
                field=where,
            )
        x = float(p)
        if not math.isfinite(x):
            raise SpecError(f"{p[:40]!r} is not finite", file=file, field=where)
        out.append(x)
    return tuple(out)


def _number(text: str | None, *, file: str | None, where: str) -> float:
    return _numbers(text, 1, file=file, where=where)[0]


def _name(el: _Element, attr: str, *, file: str | None, where: str) -> str:
    value = el.attrs.get(attr)
    if value is None or not value.strip():
        raise SpecError(f"<{el.tag}> needs a {attr!r} attribute", file=file, field=where)
    if len(value) > 256 or any(ord(c) < 32 or c in '"<>&' for c in value):
        raise SpecError(f"<{el.tag}> {attr!r} is not a usable name", file=file, field=where)
    return value


def _origin(
    el: _Element | None, *, file: str | None, where: str
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    if el is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    xyz = _numbers(el.attrs.get("xyz", "0 0 0"), 3, file=file, where=f"{where} origin xyz")
    rpy = _numbers(el.attrs.get("rpy", "0 0 0"), 3, file=file, where=f"{where} origin rpy")
    if max(abs(v) for v in xyz) > _MAX_LENGTH:
        raise SpecError(
            f"origin more than {_MAX_LENGTH:g} m away", file=file, field=f"{where} origin"
        )
    if max(abs(v) for v in rpy) > 100.0:
        raise SpecError("rpy beyond 100 rad", file=file, field=f"{where} origin")
    return xyz, rpy


# --------------------------------------------------------------------------- URDF


def read_urdf(path: str | Path, *, shown: str | None = None) -> UrdfTree:
    """Read and validate a URDF file (see :func:`parse_urdf`).

    Raises:
        SpecError: unreadable, too large, or invalid (the message names the element).
    """
    path = Path(path)
    shown = shown or str(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise SpecError(f"{size} bytes exceed the limit of {MAX_FILE_BYTES}", file=shown)
        with path.open("rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise SpecError(f"cannot read URDF: {exc.strerror or exc}", file=shown) from None
    if len(data) > MAX_FILE_BYTES:
        raise SpecError(f"more than {MAX_FILE_BYTES} bytes", file=shown)
    return parse_urdf(data, source=shown)


def parse_urdf(data: bytes | str, *, source: str | None = None) -> UrdfTree:
    """Parse and validate URDF text: structure, numbers, inertia, and the tree.

    Args:
        data: The URDF (bytes or str).
        source: File name for messages.

    Returns:
        The tree (one root, no loops, every link reached).

    Raises:
        SpecError: malformed XML, a DTD or entity, a bad number, a non-physical inertia,
            a missing parent, two roots, a loop, too many links (names the element).
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    if len(data) > MAX_FILE_BYTES:
        raise SpecError(f"more than {MAX_FILE_BYTES} bytes", file=source)
    file = source
    root = _parse_xml(data, source)
    if root.tag != "robot":
        raise SpecError(f"the root element is <{root.tag[:40]}>, not <robot>", file=file)
    robot_name = root.attrs.get("name", "robot")
    link_els = root.findall("link")
    joint_els = root.findall("joint")
    if not link_els:
        raise SpecError("no <link> element", file=file)
    if len(link_els) > MAX_URDF_LINKS:
        raise SpecError(f"{len(link_els)} links exceed the cap of {MAX_URDF_LINKS}", file=file)
    if len(joint_els) > MAX_URDF_LINKS:
        raise SpecError(f"{len(joint_els)} joints exceed the cap of {MAX_URDF_LINKS}", file=file)

    links: dict[str, UrdfLink] = {}
    for i, el in enumerate(link_els):
        name = _name(el, "name", file=file, where=f"link[{i}]")
        if name in links:
            raise SpecError("link name used twice", file=file, field=f"link {name!r}")
        links[name] = _read_link(el, name, file)

    joints: dict[str, UrdfJoint] = {}
    parent_of: dict[str, str] = {}
    for i, el in enumerate(joint_els):
        name = _name(el, "name", file=file, where=f"joint[{i}]")
        if name in joints:
            raise SpecError("joint name used twice", file=file, field=f"joint {name!r}")
        joint = _read_joint(el, name, file)
        for end in ("parent", "child"):
            ln = getattr(joint, end)
            if ln not in links:
                raise SpecError(
                    f"{end} link {ln[:80]!r} does not exist", file=file, field=f"joint {name!r}"
                )
        if joint.parent == joint.child:
            raise SpecError("joint connects a link to itself", file=file, field=f"joint {name!r}")
        if joint.child in parent_of:
            raise SpecError(
                f"link {joint.child!r} has two parent joints ({parent_of[joint.child]!r} and "
                f"{name!r}): a URDF is a tree",
                file=file,
                field=f"joint {name!r}",
            )
        parent_of[joint.child] = name
        joints[name] = joint
    for joint in joints.values():
        if joint.mimic is not None and joint.mimic not in joints:
            raise SpecError(
                f"mimics joint {joint.mimic!r}, which does not exist",
                file=file,
                field=f"joint {joint.name!r}",
            )

    roots = [n for n in links if n not in parent_of]
    if not roots:
        raise SpecError("no root link: the joints form a loop", file=file)
    if len(roots) > 1:
        shown = ", ".join(repr(r) for r in roots[:5]) + (" ..." if len(roots) > 5 else "")
        raise SpecError(
            f"{len(roots)} root links ({shown}): a URDF has one root (a link without a parent)",
            file=file,
        )
    children: dict[str, list[str]] = {}
    for joint in joints.values():
        children.setdefault(joint.parent, []).append(joint.child)
    seen = {roots[0]}
    todo = [roots[0]]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in seen:
                seen.add(child)
                todo.append(child)
    if len(seen) != len(links):
        lost = [n for n in links if n not in seen]
        raise SpecError(
            f"the joints form a loop through links {', '.join(repr(n) for n in lost[:5])} "
            "(not reachable from the root)",
            file=file,
        )
    return UrdfTree(
        name=robot_name,
        links=tuple(links.values()),
        joints=tuple(joints.values()),
        root=roots[0],
        source=source,
    )


def _read_link(el: _Element, name: str, file: str | None) -> UrdfLink:
    where = f"link {name!r}"
    points = _geometry_points(el, where, file)
    inertials = el.findall("inertial")
    if not inertials:
        return UrdfLink(name=name, geometry_points=points)
    if len(inertials) > 1:
        raise SpecError("more than one <inertial>", file=file, field=where)
    inert = inertials[0]
    xyz, rpy = _origin(inert.find("origin"), file=file, where=f"{where} inertial")
    mass_el = inert.find("mass")
    if mass_el is None:
        raise SpecError("<inertial> without <mass>", file=file, field=where)
    mass = _number(mass_el.attrs.get("value"), file=file, where=f"{where} inertial mass")
    if mass < 0 or mass > _MAX_MASS:
        raise SpecError(
            f"mass must be >= 0 and at most {_MAX_MASS:g} kg, got {mass:g}",
            file=file,
            field=f"{where} inertial mass",
        )
    in_el = inert.find("inertia")
    if in_el is None:
        raise SpecError("<inertial> without <inertia>", file=file, field=where)
    keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    values = tuple(
        _number(in_el.attrs.get(k), file=file, where=f"{where} inertial inertia {k}") for k in keys
    )
    if max(abs(v) for v in values) > 1e6:
        raise SpecError("inertia beyond 1e6 kg m^2", file=file, field=f"{where} inertial inertia")
    if mass == 0:
        if any(v != 0 for v in values):
            raise SpecError(
                "zero mass with a nonzero inertia: no rigid body has it",
                file=file,
                field=f"{where} inertial",
            )
    elif any(v != 0 for v in values):  # all zero: a point mass (a rigid body's limit)
        values = check_inertia(values, file=file, fieldname=f"{where} inertial inertia")
    return UrdfLink(
        name=name,
        mass=mass,
        com_xyz=xyz,
        com_rpy=rpy,
        inertia=values,
        has_inertial=True,
        geometry_points=points,
    )


def _geometry_points(el: _Element, where: str, file: str | None) -> tuple:
    """Extreme points of the primitive shapes of a link (meshes are not read)."""
    import numpy as np

    from platvib.model.dh import pose_matrix

    points: list[tuple[float, float, float]] = []
    for kind in ("visual", "collision"):
        for shape_el in el.findall(kind):
            geom = shape_el.find("geometry")
            if geom is None:
                continue
            xyz, rpy = _origin(shape_el.find("origin"), file=file, where=f"{where} {kind}")
            local: list[tuple[float, float, float]] = []
            for prim in geom.children:
                w = f"{where} {kind} {prim.tag[:20]}"
                if prim.tag == "box":
                    sx, sy, sz = _numbers(prim.attrs.get("size"), 3, file=file, where=f"{w} size")
                    local += [
                        (a * sx / 2, b * sy / 2, c * sz / 2)
                        for a in (-1, 1)
                        for b in (-1, 1)
                        for c in (-1, 1)
                    ]
                elif prim.tag == "cylinder":
                    r = _number(prim.attrs.get("radius"), file=file, where=f"{w} radius")
                    h = _number(prim.attrs.get("length"), file=file, where=f"{w} length")
                    local += [
                        (a * r, b * r, c * h / 2)
                        for a, b in ((1, 0), (-1, 0), (0, 1), (0, -1))
                        for c in (-1, 1)
                    ]
                elif prim.tag == "sphere":
                    r = _number(prim.attrs.get("radius"), file=file, where=f"{w} radius")
                    local += [(r, 0, 0), (-r, 0, 0), (0, r, 0), (0, -r, 0), (0, 0, r), (0, 0, -r)]
            if local:
                t = pose_matrix(xyz, rpy)
                pts = (t[:3, :3] @ np.array(local, dtype=float).T).T + t[:3, 3]
                if not np.all(np.isfinite(pts)) or np.max(np.abs(pts)) > _MAX_LENGTH:
                    raise SpecError("geometry out of range", file=file, field=f"{where} {kind}")
                points += [tuple(float(v) for v in p) for p in pts]
    return tuple(points)


def _read_joint(el: _Element, name: str, file: str | None) -> UrdfJoint:
    where = f"joint {name!r}"
    jtype = el.attrs.get("type")
    if jtype not in _URDF_JOINT_TYPES:
        raise SpecError(
            f"type {str(jtype)[:40]!r} is not supported "
            f"(supported: {', '.join(_URDF_JOINT_TYPES)})",
            file=file,
            field=where,
        )
    ends = {}
    for end in ("parent", "child"):
        els = el.findall(end)
        if len(els) != 1:
            raise SpecError(f"needs exactly one <{end}>", file=file, field=where)
        ends[end] = _name(els[0], "link", file=file, where=f"{where} {end}")
    xyz, rpy = _origin(el.find("origin"), file=file, where=where)
    axis = (1.0, 0.0, 0.0)
    if el.find("axis") is not None:
        axis = _numbers(
            el.find("axis").attrs.get("xyz", "1 0 0"), 3, file=file, where=f"{where} axis"
        )
    norm = math.sqrt(sum(a * a for a in axis))
    if jtype != "fixed":
        if not norm > 1e-9:
            raise SpecError(f"zero axis {list(axis)}", file=file, field=f"{where} axis")
        if max(abs(a) for a in axis) > 1e6:
            raise SpecError("axis out of range", file=file, field=f"{where} axis")
        if norm != 1.0:
            axis = tuple(a / norm for a in axis)
    lower = upper = effort = None
    lim = el.find("limit")
    if lim is not None:
        if "lower" in lim.attrs:
            lower = _number(lim.attrs["lower"], file=file, where=f"{where} limit lower")
        if "upper" in lim.attrs:
            upper = _number(lim.attrs["upper"], file=file, where=f"{where} limit upper")
        if "effort" in lim.attrs:
            effort = _number(lim.attrs["effort"], file=file, where=f"{where} limit effort")
    elif jtype in ("revolute", "prismatic"):
        raise SpecError(f"a {jtype} joint needs a <limit>", file=file, field=where)
    for v in (lower, upper):
        if v is not None and abs(v) > 1e6:
            raise SpecError("limit out of range", file=file, field=f"{where} limit")
    mimic = None
    mim = el.find("mimic")
    if mim is not None:
        mimic = _name(mim, "joint", file=file, where=f"{where} mimic")
    return UrdfJoint(
        name=name,
        type=jtype,
        parent=ends["parent"],
        child=ends["child"],
        xyz=xyz,
        rpy=rpy,
        axis=axis,
        lower=lower,
        upper=upper,
        effort=effort,
        mimic=mimic,
    )


# --------------------------------------------------------------------------- the arm


@dataclass(frozen=True)
class ArmJoint:
    """A moving joint of a URDF arm, as ``ModelSpec.joints`` lists it.

    Attributes:
        name: Joint (DOF) name, as in the URDF.
        joint: ``"revolute"`` (also for URDF ``continuous``) or ``"prismatic"``.
        stiffness: Joint stiffness [N m/rad or N/m].
        damping: Absolute damping [N m s/rad or N s/m], or None.
        damping_ratio: Damping ratio, or None (exactly one of the two is set).
        range: Joint range from the URDF limits [rad or m], or None (continuous).
        effort: URDF effort limit [N m or N], or None.
    """

    name: str
    joint: str
    stiffness: float
    damping: float | None = None
    damping_ratio: float | None = None
    range: tuple[float, float] | None = None
    effort: float | None = None

    def __post_init__(self) -> None:
        from platvib.model.checks import Checker, check_joint_data

        chk = Checker(None)
        if self.joint not in JOINT_TYPES:
            raise chk.fail("joint", f"must be one of {', '.join(JOINT_TYPES)}, got {self.joint!r}")
        if not isinstance(self.name, str) or not _JOINT_NAME.match(self.name):
            raise chk.fail(
                "name", f"joint name {self.name!r} must be letters, digits, '_', '.', '-'"
            )
        check_joint_data(chk, self)


@dataclass(frozen=True)
class UrdfArm:
    """An arm from a URDF, ready to mount: its moving chain and the rigidly carried rest.

    Attributes:
        source: The URDF file (as shown in messages).
        robot: The example-robot-data name, or None for a user's file.
        base_link: The link fixed to the platform (at the mount transform).
        tip_link: The link whose frame origin is the tool point.
        joints: The moving joints, base to tip.
        links: The URDF links of the subtree of ``base_link``.
        urdf_joints: The URDF joints of that subtree, as mounted: chain joints movable
            (continuous as revolute), every other joint fixed (locked, origin composed).
        locked: Movable URDF joints locked (off the chain or past the tip), with their value.
        warnings: Suspicious data found (also issued as :class:`ArmDataWarning`).
    """

    source: str
    robot: str | None
    base_link: str
    tip_link: str
    joints: tuple[ArmJoint, ...]
    links: tuple[UrdfLink, ...]
    urdf_joints: tuple[UrdfJoint, ...]
    locked: tuple[tuple[str, float], ...] = ()
    warnings: tuple[str, ...] = field(default=(), compare=False)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Moving joint names, base to tip."""
        return tuple(j.name for j in self.joints)

    @property
    def mass(self) -> float:
        """Total mass of the arm, base link and carried parts included [kg]."""
        return float(sum(lk.mass for lk in self.links))

    def with_joint_data(self, joints: Sequence[ArmJoint]) -> UrdfArm:
        """The same arm with other joint stiffness/damping (same names, same order)."""
        if tuple(j.name for j in joints) != self.joint_names:
            raise SpecError("joint names differ from the arm's", file=self.source, field="arm")
        return dataclasses.replace(self, joints=tuple(joints))


def _chain(tree: UrdfTree, base: str, tip: str) -> list[UrdfJoint]:
    """Joints from ``base`` down to ``tip`` (``tip`` must be in the subtree of ``base``)."""
    path = []
    link = tip
    while link != base:
        j = tree.parent_joint(link)
        if j is None:
            raise SpecError(
                f"tip_link {tip!r} is not below base_link {base!r}",
                file=tree.source,
                field="arm.tip_link",
            )
        path.append(j)
        link = j.parent
    return path[::-1]


def _subtree(tree: UrdfTree, base: str) -> tuple[list[str], list[UrdfJoint]]:
    """Links and joints of the subtree of ``base``, in depth-first (Pinocchio) order."""
    links, joints = [base], []
    todo = [base]
    while todo:
        link = todo.pop()
        kids = tree.children(link)
        for j in kids:
            joints.append(j)
            links.append(j.child)
        todo.extend(j.child for j in reversed(kids))
    return links, joints


def default_tip(tree: UrdfTree, base: str) -> str:
    """The chain's tool frame: follow the branch with the moving joints down from ``base``.

    At a branching, the branch whose subtree holds the most moving joints is taken; a tie
    between branches that both move (a two-finger gripper) is an error asking for
    ``tip_link``. Past the last moving joint, a single chain of fixed joints is followed to
    its end (the vendor's tool frame); several fixed leaves stop at the last moving link.
    """
    memo: dict[str, int] = {}

    def moving(link: str) -> int:
        if link not in memo:
            memo[link] = sum((j.type != "fixed") + moving(j.child) for j in tree.children(link))
        return memo[link]

    # iterative memo fill (deep trees must not hit the recursion limit)
    order, _ = _subtree(tree, base)
    for link in reversed(order):
        memo[link] = sum((j.type != "fixed") + memo[j.child] for j in tree.children(link))
    link = base
    while True:
        kids = tree.children(link)
        if not kids:
            return link
        score = [(j.type != "fixed") + moving(j.child) for j in kids]
        best = max(score)
        if best == 0:
            if len(kids) == 1:
                link = kids[0].child
                continue
            return link
        winners = [j for j, s in zip(kids, score) if s == best]
        if len(winners) > 1:
            raise SpecError(
                f"the URDF branches at link {link!r} into "
                f"{', '.join(repr(j.child) for j in winners)} "
                "with as many moving joints each: give arm.tip_link",
                file=tree.source,
                field="arm.tip_link",
            )
        link = winners[0].child


def _lock_origin(joint: UrdfJoint, value: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Origin xyz/rpy of a movable joint locked at ``value``."""
    if value == 0.0:
        return joint.xyz, joint.rpy
    import numpy as np

    from platvib.model.dh import matrix_rpy, pose_matrix

    t = pose_matrix(joint.xyz, joint.rpy)
    axis = np.asarray(joint.axis)
    motion = np.eye(4)
    if joint.type == "prismatic":
        motion[:3, 3] = axis * value
    else:
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        motion[:3, :3] = np.eye(3) + math.sin(value) * k + (1 - math.cos(value)) * (k @ k)
    t = t @ motion
    return tuple(float(v) for v in t[:3, 3]), tuple(float(v) for v in matrix_rpy(t[:3, :3]))


def build_arm(
    tree: UrdfTree,
    *,
    base_link: str | None = None,
    tip_link: str | None = None,
    joint_data: Mapping[str, Mapping[str, Any]] | None = None,
    robot: str | None = None,
) -> UrdfArm:
    """The arm of a URDF tree between two links.

    Args:
        tree: The validated URDF.
        base_link: Link fixed to the platform (default: the root).
        tip_link: Link of the tool point (default: :func:`default_tip`).
        joint_data: Per joint name: ``stiffness``, ``damping`` / ``damping_ratio``
            (default: stiffness 1e4 and damping ratio 0.1, placeholders for tests).
        robot: The example-robot-data name, if any.

    Raises:
        SpecError: unknown links, no moving joint, a mimic joint on the chain, a chain longer
            than ``spec.MAX_LINKS``, a moving body without mass, a bad joint name.
    """
    file = tree.source
    names = {lk.name for lk in tree.links}
    base = base_link if base_link is not None else tree.root
    if base not in names:
        raise SpecError(f"no link {base!r} in the URDF", file=file, field="arm.base_link")
    tip = tip_link if tip_link is not None else default_tip(tree, base)
    if tip not in names:
        raise SpecError(f"no link {tip!r} in the URDF", file=file, field="arm.tip_link")
    chain = _chain(tree, base, tip)
    moving = [j for j in chain if j.type != "fixed"]
    if not moving:
        raise SpecError(
            f"no moving joint between {base!r} and {tip!r}", file=file, field="arm.tip_link"
        )
    if len(moving) > MAX_LINKS:
        raise SpecError(
            f"the chain from {base!r} to {tip!r} has {len(moving)} moving joints, more than "
            f"the cap of {MAX_LINKS}",
            file=file,
            field="arm",
        )
    for j in moving:
        if j.mimic is not None:
            raise SpecError(
                f"mimics joint {j.mimic!r}: mimic joints on the arm's chain are not supported "
                "(choose a tip_link before it)",
                file=file,
                field=f"joint {j.name!r}",
            )
        if not _JOINT_NAME.match(j.name):
            raise SpecError(
                "a moving joint's name must be letters, digits, '_', '.', '-' (at most 128)",
                file=file,
                field=f"joint {j.name!r}",
            )
        why = reserved_reason(j.name)
        if why:
            raise SpecError(
                f"a moving joint's name must be not one of the names platvib generates: it {why}",
                file=file,
                field=f"joint {j.name!r}",
            )
        if j.type in ("revolute", "prismatic"):
            if j.lower is not None and j.upper is not None and not j.lower < j.upper:
                raise SpecError(
                    f"limit lower {j.lower:g} must be below upper {j.upper:g}",
                    file=file,
                    field=f"joint {j.name!r} limit",
                )
    sub_links, sub_joints = _subtree(tree, base)
    moving_names = {j.name for j in moving}

    # every moving joint must carry mass: its child and everything rigidly attached to it
    link_by = {lk.name: lk for lk in tree.links}
    for j in moving:
        mass = _rigid_mass(tree, j.child, moving_names, link_by)
        if not mass > 0:
            child = link_by[j.child]
            why = "has no <inertial>" if not child.has_inertial else "has zero mass"
            raise SpecError(
                f"moves link {j.child!r}, which {why}, and nothing with mass is attached to it",
                file=file,
                field=f"joint {j.name!r}",
            )

    mounted: list[UrdfJoint] = []
    locked: list[tuple[str, float]] = []
    for j in sub_joints:
        if j.name in moving_names:
            mounted.append(
                dataclasses.replace(j, type="revolute" if j.type == "continuous" else j.type)
            )
        elif j.type == "fixed":
            mounted.append(j)
        else:
            value = 0.0
            if j.type != "continuous" and j.lower is not None and j.upper is not None:
                value = min(max(0.0, j.lower), j.upper)
            xyz, rpy = _lock_origin(j, value)
            mounted.append(dataclasses.replace(j, type="fixed", xyz=xyz, rpy=rpy, mimic=None))
            locked.append((j.name, value))
    data = joint_data or {}
    arm_joints = []
    for j in moving:
        d = dict(data.get(j.name, {"stiffness": 1.0e4, "damping_ratio": 0.1}))
        rng = None
        if j.type != "continuous" and j.lower is not None and j.upper is not None:
            rng = (j.lower, j.upper)
        try:
            arm_joints.append(
                ArmJoint(
                    name=j.name,
                    joint="prismatic" if j.type == "prismatic" else "revolute",
                    stiffness=d.get("stiffness"),
                    damping=d.get("damping"),
                    damping_ratio=d.get("damping_ratio"),
                    range=rng,
                    effort=j.effort,
                )
            )
        except SpecError as exc:
            raise SpecError(exc.message, file=file, field=f"arm.{exc.field} ({j.name})") from None
    kept = tuple(link_by[n] for n in sub_links)
    arm = UrdfArm(
        source=file or "urdf",
        robot=robot,
        base_link=base,
        tip_link=tip,
        joints=tuple(arm_joints),
        links=kept,
        urdf_joints=tuple(mounted),
        locked=tuple(locked),
        warnings=tuple(suspicious_data(tree, sub_links)),
    )
    return arm


def _rigid_mass(tree: UrdfTree, link: str, moving: set[str], link_by) -> float:
    """Mass of ``link`` and everything attached to it without a moving chain joint."""
    total = 0.0
    todo = [link]
    while todo:
        ln = todo.pop()
        total += link_by[ln].mass
        todo.extend(j.child for j in tree.children(ln) if j.name not in moving)
    return total


# --------------------------------------------------------------------------- warnings


#: A link's radius of gyration may exceed its size (the largest distance from its CoM to
#: its joints, geometry primitives, and 0.05 m of housing) by this factor before a warning.
GYRATION_FACTOR = 2.0
#: The CoM may lie this many link sizes (and at least 0.1 m) away from the link's joints
#: and geometry before a warning.
COM_FACTOR = 1.0


def suspicious_data(tree: UrdfTree, link_names: Sequence[str] | None = None) -> list[str]:
    """Warnings about legal but implausible inertial data (no meshes read).

    For each link with mass, its size is taken from the points known without meshes:
    the link's own frame origin, its child joints' origins and the extreme points of its
    primitive shapes. A rigid body inside a ball of radius ``R`` about its CoM has every
    moment at most ``m R^2``; the check warns when the largest principal moment gives a
    radius of gyration ``sqrt(I_max / m)`` above ``GYRATION_FACTOR`` times that size
    (plus 0.05 m for the housing), and when the CoM is farther than ``COM_FACTOR`` link
    sizes (at least 0.1 m) from every known point of the link.
    """
    import numpy as np

    from platvib.model.checks import inertia_matrix
    from platvib.model.dh import rpy_matrix

    out: list[str] = []
    names = set(link_names) if link_names is not None else None
    for link in tree.links:
        if names is not None and link.name not in names:
            continue
        if not link.mass > 0:
            continue
        pts = [np.zeros(3)] + [np.array(j.xyz) for j in tree.children(link.name)]
        pts += [np.array(p) for p in link.geometry_points]
        pts_arr = np.array(pts)
        com = np.array(link.com_xyz)
        dist = np.linalg.norm(pts_arr - com, axis=1)
        span = float(np.max(np.linalg.norm(pts_arr[:, None] - pts_arr[None], axis=2)))
        size = float(np.max(dist)) + 0.05
        rot = rpy_matrix(*link.com_rpy)
        eig = np.linalg.eigvalsh(rot @ np.array(inertia_matrix(link.inertia)) @ rot.T)
        gyration = math.sqrt(max(float(eig[-1]), 0.0) / link.mass)
        if gyration > GYRATION_FACTOR * size:
            equiv = math.sqrt(2.0 * float(eig[-1]) / link.mass)
            out.append(
                f"link {link.name!r}: inertia implausible for its mass and size: "
                f"{link.mass:g} kg with a principal moment of {float(eig[-1]):.3g} kg m^2 "
                f"(radius of gyration {gyration:.3g} m, a {equiv:.2g} m radius cylinder) "
                f"on a link whose known points lie within {size - 0.05:.3g} m of its CoM"
            )
        far = float(np.min(dist))
        if far > max(COM_FACTOR * span, 0.1):
            out.append(
                f"link {link.name!r}: centre of mass {far:.3g} m away from the link's joints and "
                f"geometry (link size {span:.3g} m)"
            )
    return out


# --------------------------------------------------------------------------- robots


def issue_warnings(arm: UrdfArm) -> None:
    """Issue an arm's suspicious-data findings as :class:`ArmDataWarning` (one line each).

    The warning's location is the URDF file itself (so Python prints one line,
    ``FILE:0: ArmDataWarning: link ...``, not a line of platvib's source).
    """
    for text in arm.warnings:
        warnings.warn_explicit(text, ArmDataWarning, filename=arm.source, lineno=0)


def shipped_arms() -> list[str]:
    """Names of the arms platvib ships a model file for (``platvib/model/builtin/<name>.toml``)."""
    return list(SHIPPED_ARMS)


def robot_urdf_path(robot: str) -> Path:
    """The URDF file example-robot-data ships for ``robot`` (the file is not loaded).

    Raises:
        SpecError: example-robot-data is not installed, or does not know the robot.
    """
    try:
        from example_robot_data import robots_loader
        from example_robot_data.utils import getModelPath
    except ImportError:
        raise SpecError(
            "arm.robot needs example-robot-data's loader: pip install example-robot-data "
            "(or give arm.urdf, the path of the URDF file)",
            field="arm.robot",
        ) from None
    if not isinstance(robot, str) or robot not in robots_loader.ROBOTS:
        known = sorted(robots_loader.ROBOTS)
        raise SpecError(
            f"example-robot-data has no robot {robot!r} (arms platvib ships: "
            f"{', '.join(SHIPPED_ARMS)}; all: {', '.join(known)})",
            field="arm.robot",
        )
    loader = robots_loader.ROBOTS[robot]
    if robot in _LOADER_OVERRIDES and hasattr(robots_loader, _LOADER_OVERRIDES[robot]):
        loader = getattr(robots_loader, _LOADER_OVERRIDES[robot])
    if not getattr(loader, "urdf_filename", ""):
        raise SpecError(
            f"robot {robot!r} has no URDF in example-robot-data (only SDF)", field="arm.robot"
        )
    sub = str(Path(loader.path) / loader.urdf_subpath / loader.urdf_filename)
    try:
        base = getModelPath(sub)
    except OSError:
        raise SpecError(
            f"example-robot-data's files for {robot!r} are not installed ({sub})",
            field="arm.robot",
        ) from None
    return Path(base) / sub


def load_arm(
    *,
    urdf: str | Path | None = None,
    robot: str | None = None,
    base_link: str | None = None,
    tip_link: str | None = None,
    joint_data: Mapping[str, Mapping[str, Any]] | None = None,
    warn: bool = True,
) -> UrdfArm:
    """Read an arm from a URDF file or an example-robot-data robot name.

    Args:
        urdf: Path of the URDF file.
        robot: Or the robot's example-robot-data name (``"ur5"``); gives the default links.
        base_link: Link fixed to the platform (default: the root).
        tip_link: Link of the tool point (default: the robot's tool frame, or
            :func:`default_tip`).
        joint_data: Per joint: ``stiffness``, ``damping`` / ``damping_ratio``.
        warn: Issue the arm's suspicious-data findings as :class:`ArmDataWarning`.

    Raises:
        SpecError: see :func:`parse_urdf` and :func:`build_arm`.
    """
    if (urdf is None) == (robot is None):
        raise SpecError("give arm.urdf or arm.robot (one of them)", field="arm")
    if robot is not None:
        path = robot_urdf_path(robot)
        shown = f"{robot} ({path.name})"
        defaults = SHIPPED_ARMS.get(robot, {})
        base_link = base_link if base_link is not None else defaults.get("base_link")
        tip_link = tip_link if tip_link is not None else defaults.get("tip_link")
    else:
        path = Path(urdf)
        shown = str(urdf)
    tree = read_urdf(path, shown=shown)
    arm = build_arm(
        tree, base_link=base_link, tip_link=tip_link, joint_data=joint_data, robot=robot
    )
    arm = dataclasses.replace(arm, source=str(path) if robot is None else shown)
    if warn:
        issue_warnings(arm)
    return arm


# --------------------------------------------------------------------------- model files

ARM_KEYS = ("urdf", "robot", "base_link", "tip_link", "stiffness", "damping", "damping_ratio")


def parse_arm_table(
    tbl: Any, *, source: str | None, base_dir: Path | None = None, chk: Any = None
) -> UrdfArm:
    """The ``[arm]`` table of a model file as a :class:`UrdfArm`.

    Args:
        tbl: The parsed table.
        source: The model file (for messages).
        base_dir: Directory relative ``urdf`` paths start from (the model file's).
        chk: The spec loader's field checker (internal).

    Raises:
        SpecError: the table or the URDF is invalid (names file and field).
    """
    from platvib.model.checks import Checker

    chk = chk or Checker(source)
    tbl = chk.table(tbl, "arm")
    chk.keys(tbl, "arm", ARM_KEYS)
    if ("urdf" in tbl) == ("robot" in tbl):
        raise chk.fail(
            "arm", "give urdf (a path) or robot (an example-robot-data name), one of them"
        )
    urdf = robot = None
    if "urdf" in tbl:
        urdf = chk.string(tbl, "urdf", "arm")
        path = Path(urdf)
        if not path.is_absolute():
            path = (base_dir or Path.cwd()) / path
        if not path.is_file():
            raise chk.fail("arm.urdf", f"no such file: {path}")
        urdf = path
    else:
        robot = chk.string(tbl, "robot", "arm")
    base_link = chk.string(tbl, "base_link", "arm", default=None)
    tip_link = chk.string(tbl, "tip_link", "arm", default=None)
    try:
        geometry = load_arm(
            urdf=urdf, robot=robot, base_link=base_link, tip_link=tip_link, warn=False
        )
    except SpecError as exc:
        if exc.file is None:
            raise SpecError(exc.message, file=source, field=exc.field) from None
        raise
    names = geometry.joint_names
    per_joint: dict[str, dict[str, Any]] = {n: {} for n in names}
    for key in ("stiffness", "damping", "damping_ratio"):
        if key not in tbl:
            continue
        raw = tbl[key]
        limit = 100.0 if key == "damping_ratio" else 1e15
        if isinstance(raw, Mapping):
            default = None
            for jn, val in raw.items():
                where = f"arm.{key}.{jn}"
                if jn == "*":
                    default = chk.value(val, where, nonnegative=True, maximum=limit)
                    continue
                if jn not in per_joint:
                    raise chk.fail(
                        where, f"unknown joint {jn!r} (joints of the arm: {', '.join(names)})"
                    )
                per_joint[jn][key] = chk.value(val, where, nonnegative=True, maximum=limit)
            if default is not None:
                for jn in names:
                    per_joint[jn].setdefault(key, default)
        else:
            value = chk.value(raw, f"arm.{key}", nonnegative=True, maximum=limit)
            for jn in names:
                per_joint[jn][key] = value
    for jn in names:
        d = per_joint[jn]
        if "stiffness" not in d:
            raise chk.fail(
                "arm.stiffness", f"no stiffness for joint {jn!r} (joints: {', '.join(names)})"
            )
        if "damping" in d and "damping_ratio" in d:
            raise chk.fail("arm.damping", f"joint {jn!r} has both damping and damping_ratio")
        if "damping" not in d and "damping_ratio" not in d:
            raise chk.fail("arm.damping_ratio", f"no damping or damping_ratio for joint {jn!r}")
    try:
        joints = [
            dataclasses.replace(
                j,
                stiffness=per_joint[j.name]["stiffness"],
                damping=per_joint[j.name].get("damping"),
                damping_ratio=per_joint[j.name].get("damping_ratio"),
            )
            for j in geometry.joints
        ]
    except SpecError as exc:
        raise chk.fail(f"arm.{exc.field}", exc.message) from None
    arm = geometry.with_joint_data(joints)
    issue_warnings(arm)
    return arm


def mount(spec: Any, arm: UrdfArm, configurations: Mapping[str, Sequence[float]] | None = None):
    """A model with its arm replaced by ``arm`` (platform, isolator, gravity kept).

    Args:
        spec: The model (``ModelSpec``).
        arm: The arm to mount at the platform's mount transform.
        configurations: Named configurations for the new arm (default: none, all zeros).
    """
    configs = {k: tuple(float(v) for v in q) for k, q in (configurations or {}).items()}
    return dataclasses.replace(spec, links=(), arm=arm, configurations=configs)
