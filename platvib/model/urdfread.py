"""Safe URDF reading: expat with every DTD, entity and external reference refused, checked values.

The URDF is untrusted input. It is parsed with the standard library's expat with every
DTD, entity and external reference refused, without network and without a recover mode;
mesh files are never opened. Every problem is a :class:`~platvib.errors.SpecError`
naming the file and the element. :mod:`platvib.model.arm` builds an arm from the tree.

Example:
    >>> from platvib.model.urdfread import parse_urdf
    >>> tree = parse_urdf(b'<robot name="r"><link name="a"/></robot>', source="r.urdf")
    >>> tree.root
    'a'
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from platvib.errors import SpecError
from platvib.model.checks import check_inertia

__all__ = [
    "MAX_ATTRIBUTE",
    "MAX_DEPTH",
    "MAX_ELEMENTS",
    "MAX_FILE_BYTES",
    "MAX_URDF_LINKS",
    "UrdfJoint",
    "UrdfLink",
    "UrdfTree",
    "parse_urdf",
    "read_urdf",
]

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

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d{1,3})?\Z")
_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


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
        """The link called ``name``.

        Args:
            name: A link name.
        """
        return self._index()[0][name]

    def parent_joint(self, link: str) -> UrdfJoint | None:
        """The joint whose child is ``link`` (None for the root).

        Args:
            link: A link name.
        """
        return self._index()[1].get(link)

    def children(self, link: str) -> list[UrdfJoint]:
        """Joints whose parent is ``link``, in file order.

        Args:
            link: A link name.
        """
        return list(self._index()[2].get(link, ()))

    def _index(self) -> tuple[dict, dict, dict]:
        """Links by name, parent joint by child, child joints by parent: built once, so that
        walking the tree is linear in its size (not links x joints)."""
        index = self.__dict__.get("_index_cache")
        if index is None:
            children: dict[str, list[UrdfJoint]] = {}
            for j in self.joints:
                children.setdefault(j.parent, []).append(j)
            index = (
                {lk.name: lk for lk in self.links},
                {j.child: j for j in self.joints},
                children,
            )
            object.__setattr__(self, "_index_cache", index)  # a cache, not a field
        return index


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
    except (LookupError, UnicodeError, TypeError) as exc:  # encoding="..." of no known codec
        text = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise SpecError(
            f"unusable XML encoding ({text}): write the URDF in UTF-8", file=source
        ) from None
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

    Args:
        path: The URDF file.
        shown: The name to show in messages instead of the path (e.g. ``panda (panda.urdf)``).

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

    joints, parent_of = _read_joints(joint_els, links, file)
    root_link = _root(links, joints, parent_of, file)
    return UrdfTree(
        name=robot_name,
        links=tuple(links.values()),
        joints=tuple(joints.values()),
        root=root_link,
        source=source,
    )


def _read_joints(
    joint_els: list[_Element], links: dict[str, UrdfLink], file: str | None
) -> tuple[dict[str, UrdfJoint], dict[str, str]]:
    """The joints by name, and the parent joint of every child link (a tree: one each)."""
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

    return joints, parent_of


def _root(
    links: dict[str, UrdfLink],
    joints: dict[str, UrdfJoint],
    parent_of: dict[str, str],
    file: str | None,
) -> str:
    """The one root link, every link reachable from it (no loops)."""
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
    return roots[0]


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
    """Extreme points of the primitive shapes of a link (meshes are not read).

    All shapes of the link are placed in one vectorised step (a link may carry tens of
    thousands of primitives: no numpy call per shape).
    """
    import numpy as np

    from platvib.model.dh import rpy_matrix

    origins, kinds, local = [], [], []
    for kind in ("visual", "collision"):
        for shape_el in el.findall(kind):
            geom = shape_el.find("geometry")
            if geom is None:
                continue
            xyz, rpy = _origin(shape_el.find("origin"), file=file, where=f"{where} {kind}")
            pts = [p for prim in geom.children for p in _primitive(prim, f"{where} {kind}", file)]
            if pts:
                origins.append(xyz + rpy)
                kinds.append(kind)
                local.append(pts)
    if not local:
        return ()
    pose = np.array(origins, dtype=float)
    rot = np.moveaxis(rpy_matrix(pose[:, 3], pose[:, 4], pose[:, 5]), -1, 0)  # (shapes, 3, 3)
    owner = np.repeat(np.arange(len(local)), [len(p) for p in local])
    flat = np.array([p for pts in local for p in pts], dtype=float)
    points = np.einsum("nij,nj->ni", rot[owner], flat) + pose[owner, :3]
    bad = ~np.all(np.isfinite(points) & (np.abs(points) <= _MAX_LENGTH), axis=1)
    if bad.any():
        kind = kinds[int(owner[np.argmax(bad)])]
        raise SpecError("geometry out of range", file=file, field=f"{where} {kind}")
    return tuple(map(tuple, points.tolist()))


def _primitive(prim: _Element, where: str, file: str | None) -> list[tuple[float, float, float]]:
    """Extreme points of one primitive (box corners, cylinder and sphere extremes) [m]."""
    w = f"{where} {prim.tag[:20]}"
    if prim.tag == "box":
        sx, sy, sz = _numbers(prim.attrs.get("size"), 3, file=file, where=f"{w} size")
        return [
            (a * sx / 2, b * sy / 2, c * sz / 2) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)
        ]
    if prim.tag == "cylinder":
        r = _number(prim.attrs.get("radius"), file=file, where=f"{w} radius")
        h = _number(prim.attrs.get("length"), file=file, where=f"{w} length")
        return [
            (a * r, b * r, c * h / 2)
            for a, b in ((1, 0), (-1, 0), (0, 1), (0, -1))
            for c in (-1, 1)
        ]
    if prim.tag == "sphere":
        r = _number(prim.attrs.get("radius"), file=file, where=f"{w} radius")
        return [(r, 0, 0), (-r, 0, 0), (0, r, 0), (0, -r, 0), (0, 0, r), (0, 0, -r)]
    return []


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
