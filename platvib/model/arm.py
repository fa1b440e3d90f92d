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

from platvib.errors import PlatvibWarning, SpecError
from platvib.model.checks import JOINT_TYPES, MAX_LINKS
from platvib.model.names import reserved_reason
from platvib.model.plausibility import suspicious_data
from platvib.model.urdfread import (
    UrdfJoint,
    UrdfLink,
    UrdfTree,
    parse_urdf,
    read_urdf,
)

__all__ = [
    "ARM_KEYS",
    "SHIPPED_ARMS",
    "ArmDataWarning",
    "ArmJoint",
    "UrdfArm",
    "build_arm",
    "load_arm",
    "mount",
    "parse_arm_table",
    "parse_urdf",
    "robot_urdf_path",
    "shipped_arms",
    "suspicious_data",
]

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


_JOINT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]{0,127}\Z")


class ArmDataWarning(PlatvibWarning):
    """Legal but suspicious data in an arm's URDF (e.g. an implausible inertia)."""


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
        """The same arm with other joint stiffness/damping (same names, same order).

        Args:
            joints: New joint data, same names and order as the arm's.
        """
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


def _default_tip(tree: UrdfTree, base: str) -> str:
    """The chain's tool frame: follow the branch with the moving joints down from ``base``.

    At a branching, the branch whose subtree holds the most moving joints is taken; a tie
    between branches that both move (a two-finger gripper) is an error asking for
    ``tip_link``. Past the last moving joint, a single chain of fixed joints is followed to
    its end (the vendor's tool frame); several fixed leaves stop at the last moving link.

    Args:
        tree: The parsed URDF.
        base: The link the chain starts from.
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
        tip_link: Link of the tool point (default: :func:`_default_tip`).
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
    tip = tip_link if tip_link is not None else _default_tip(tree, base)
    if tip not in names:
        raise SpecError(f"no link {tip!r} in the URDF", file=file, field="arm.tip_link")
    moving = [j for j in _chain(tree, base, tip) if j.type != "fixed"]
    _check_moving(tree, moving, base, tip)
    sub_links, sub_joints = _subtree(tree, base)
    moving_names = {j.name for j in moving}
    mounted, locked = _mounted_joints(sub_joints, moving_names)
    link_by = {lk.name: lk for lk in tree.links}
    return UrdfArm(
        source=file or "urdf",
        robot=robot,
        base_link=base,
        tip_link=tip,
        joints=_arm_joints(moving, joint_data or {}, file),
        links=tuple(link_by[n] for n in sub_links),
        urdf_joints=tuple(mounted),
        locked=tuple(locked),
        warnings=tuple(suspicious_data(tree, sub_links)),
    )


def _check_moving(tree: UrdfTree, moving: list[UrdfJoint], base: str, tip: str) -> None:
    """The moving chain: not empty, not too long, no mimic, usable names and limits, mass."""
    file = tree.source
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
    # every moving joint must carry mass: its child and everything rigidly attached to it
    moving_names = {j.name for j in moving}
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
        if j.type != "prismatic" and not any(k.type != "fixed" for k in _below(tree, j.child)):
            inertia, link = _axial_inertia(tree, j, link_by)
            if not inertia > 1e-12 * mass:  # radius of gyration below a micrometre
                raise SpecError(
                    f"turns no inertia about its axis: link {link!r} has mass but "
                    "an all-zero inertia with its centre of mass on the axis (the mass matrix "
                    "is singular): give the link's inertia",
                    file=file,
                    field=f"joint {j.name!r}",
                )


def _below(tree: UrdfTree, link: str) -> list[UrdfJoint]:
    """Every joint in the subtree of ``link``."""
    out, todo = [], [link]
    while todo:
        for j in tree.children(todo.pop()):
            out.append(j)
            todo.append(j.child)
    return out


def _axial_inertia(tree: UrdfTree, joint: UrdfJoint, link_by) -> tuple[float, str]:
    """Moment of inertia about a revolute joint's axis of the rigid subtree it turns [kg m^2].

    Returns it with the name of the heaviest link of that subtree (for the message).
    """
    import numpy as np

    from platvib.model.checks import inertia_matrix
    from platvib.model.dh import pose_matrix

    axis = np.asarray(joint.axis, dtype=float)
    total, heaviest = 0.0, (0.0, joint.child)
    todo = [(joint.child, np.eye(4))]
    while todo:
        name, frame = todo.pop()
        link = link_by[name]
        if link.mass > 0:
            com = frame @ pose_matrix(link.com_xyz, link.com_rpy)
            inertia = com[:3, :3] @ np.asarray(inertia_matrix(link.inertia)) @ com[:3, :3].T
            off_axis = com[:3, 3] - (com[:3, 3] @ axis) * axis
            total += float(axis @ inertia @ axis) + link.mass * float(off_axis @ off_axis)
            heaviest = max(heaviest, (link.mass, name))
        todo.extend((k.child, frame @ pose_matrix(k.xyz, k.rpy)) for k in tree.children(name))
    return total, heaviest[1]


def _mounted_joints(
    sub_joints: list[UrdfJoint], moving_names: set[str]
) -> tuple[list[UrdfJoint], list[tuple[str, float]]]:
    """The subtree's joints as mounted (chain joints movable, the rest fixed) and the locked."""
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
    return mounted, locked


def _arm_joints(
    moving: list[UrdfJoint], data: Mapping[str, Mapping[str, Any]], file: str | None
) -> tuple[ArmJoint, ...]:
    """The moving joints with their stiffness and damping (placeholders when not given)."""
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
    return tuple(arm_joints)


def _rigid_mass(tree: UrdfTree, link: str, moving: set[str], link_by) -> float:
    """Mass of ``link`` and everything attached to it without a moving chain joint."""
    total = 0.0
    todo = [link]
    while todo:
        ln = todo.pop()
        total += link_by[ln].mass
        todo.extend(j.child for j in tree.children(ln) if j.name not in moving)
    return total


# --------------------------------------------------------------------------- robots


def _issue_warnings(arm: UrdfArm) -> None:
    """Issue an arm's suspicious-data findings as :class:`ArmDataWarning` (one line each).

    The warning's location is the URDF file itself (so Python prints one line,
    ``FILE:0: ArmDataWarning: link ...``, not a line of platvib's source).

    Args:
        arm: The arm read from a URDF.
    """
    for text in arm.warnings:
        warnings.warn_explicit(text, ArmDataWarning, filename=arm.source, lineno=0)


def shipped_arms() -> list[str]:
    """Names of the arms platvib ships a model file for (``platvib/model/builtin/<name>.toml``)."""
    return list(SHIPPED_ARMS)


def robot_urdf_path(robot: str) -> Path:
    """The URDF file example-robot-data ships for ``robot`` (the file is not loaded).

    Args:
        robot: A robot name example-robot-data knows (``ur5``, ``panda``, ...).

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
            :func:`_default_tip`).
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
        _issue_warnings(arm)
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
    per_joint = _per_joint_data(chk, tbl, names)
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
    _issue_warnings(arm)
    return arm


def _per_joint_data(chk: Any, tbl: Mapping[str, Any], names: Sequence[str]) -> dict:
    """Stiffness and damping of every joint from ``[arm]`` (one value, or a table by name)."""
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
    return per_joint


def mount(spec: Any, arm: UrdfArm, configurations: Mapping[str, Sequence[float]] | None = None):
    """A model with its arm replaced by ``arm`` (platform, isolator, gravity kept).

    Args:
        spec: The model (``ModelSpec``).
        arm: The arm to mount at the platform's mount transform.
        configurations: Named configurations for the new arm (default: none, all zeros).
    """
    configs = {k: tuple(float(v) for v in q) for k, q in (configurations or {}).items()}
    return dataclasses.replace(spec, links=(), arm=arm, configurations=configs)
