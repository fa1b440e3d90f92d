"""What a mode drawing shows: the bodies' corner points moved by a displacement of the DOFs.

One function, :func:`scene`, places every drawn part in the ground frame for a displacement
``dq`` of the free DOFs (a mode shape times a scale): the platform box and the unsprung box
(their poses from the kinematic chain, so that they heave, pitch and roll with the model),
the isolator mounts (springs from the unsprung body to the platform), the wheels (discs at
their contact points, carried by the body that sits on them), and the arm (its joint frames
and the tool). The matplotlib figures (:mod:`platvib.plot.modeshapes`) and the 3-D HTML
animation (:mod:`platvib.report`) both draw from it, so a test of the geometry is a test
of the drawings.

The platform box has the model's ``[platform] size`` when given; otherwise a schematic
size (from the wheel and mount footprint, or from the arm's reach) and ``schematic`` set.
The unsprung box has the platform's footprint and a third of its height (always
schematic: the model gives no size for it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from platvib.analysis.kinematics import frame_poses
from platvib.analysis.linear import LinearModel

__all__ = ["Box", "Scene", "auto_scale", "mode_scene", "scene"]

#: Corner signs of a box, corner k has the signs of the bits of k (x: bit 0, y: 1, z: 2).
_SIGNS = np.array([[(k >> b & 1) * 2 - 1 for b in range(3)] for k in range(8)], dtype=float)
#: The 12 edges of a box: corners that differ in one sign.
BOX_EDGES = tuple((a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1)


@dataclass(frozen=True, eq=False)
class Box:
    """A rigid box in the ground frame.

    Attributes:
        name: ``"platform"`` or ``"unsprung"``.
        centre: Its centre (the body's CoM frame) [m].
        rotation: Its axes in the ground frame (3x3).
        half: Half sizes along its own axes [m].
        schematic: True when the size is not the model's.
    """

    name: str
    centre: np.ndarray
    rotation: np.ndarray
    half: np.ndarray
    schematic: bool

    @property
    def corners(self) -> np.ndarray:
        """The 8 corners [m], shape ``(8, 3)`` (corner k: signs of the bits of k)."""
        return self.centre + (_SIGNS * self.half) @ self.rotation.T

    def edges(self) -> np.ndarray:
        """The 12 edges as a polyline with NaN breaks, shape ``(36, 3)`` (for plotting)."""
        c = self.corners
        gap = np.full(3, np.nan)
        return np.array([p for a, b in BOX_EDGES for p in (c[a], c[b], gap)])

    def tilt(self) -> tuple[float, float]:
        """``(pitch, roll)`` of the box [rad]: rotation about y and about x (small or not)."""
        r = self.rotation
        return float(np.arctan2(-r[2, 0], r[0, 0])), float(np.arctan2(r[2, 1], r[2, 2]))


@dataclass(frozen=True, eq=False)
class Scene:
    """Every drawn part of the model at one displacement, in the ground frame [m].

    Attributes:
        arm: Polyline of the arm: platform centre, each arm joint frame, tool; ``(k, 3)``.
        arm_names: Names of the arm's points (``"platform"``, joint names, ``"tool"``).
        boxes: Platform box, and the unsprung box with an isolator.
        mounts: Isolator springs: one zigzag polyline ``(p, 3)`` per mount.
        wheels: One disc outline ``(p, 3)`` per wheel (in the body's x-z plane).
        contacts: Wheel contact points ``(N, 3)`` (empty without wheels).
    """

    arm: np.ndarray
    arm_names: tuple[str, ...]
    boxes: tuple[Box, ...]
    mounts: tuple[np.ndarray, ...]
    wheels: tuple[np.ndarray, ...]
    contacts: np.ndarray

    @property
    def tool(self) -> np.ndarray:
        """The tool point [m]."""
        return self.arm[-1]

    def box(self, name: str) -> Box | None:
        """The box of that name, or None.

        Args:
            name: ``"platform"`` or ``"unsprung"``.
        """
        return next((b for b in self.boxes if b.name == name), None)

    def points(self) -> np.ndarray:
        """Every drawn point (for the extent of a figure), shape ``(P, 3)``."""
        parts = [self.arm] + [b.corners for b in self.boxes] + list(self.mounts)
        parts += list(self.wheels)
        return np.vstack(parts)


def _body_joint(lin: LinearModel, suffix: str) -> str | None:
    """The joint whose frame is a platform body's CoM frame (``s``: platform, ``u``: unsprung)."""
    name = f"roll_{suffix}" if lin.spec.platform.rocking else f"z_{suffix}"
    return name if name in lin.dof_names else None


def platform_half(spec, reach: float) -> tuple[np.ndarray, bool]:
    """Half sizes of the platform box [m] and whether they are schematic: the model's
    ``size``, else a box around its wheels and mounts, else one scaled to the arm's reach (as
    the figures draw it and the feasibility check uses it).

    Args:
        spec: The model.
        reach: The arm's reach [m] (scales a schematic box).
    """
    if spec.platform.size is not None:
        return 0.5 * np.asarray(spec.platform.size, dtype=float), False
    pts = [w.xyz for w in spec.platform.wheels]
    if spec.isolator is not None:
        pts += [m.xyz for m in spec.isolator.mounts]
    if pts:
        xy = np.abs(np.asarray(pts, dtype=float)[:, :2]).max(axis=0)
        hx, hy = max(xy[0], 0.1 * reach), max(xy[1], 0.1 * reach)
        return np.array([hx, hy, 0.25 * min(hx, hy)]), True
    return np.array([0.35, 0.25, 0.06]) * reach, True


def _move(pose0, pose1, points: np.ndarray) -> np.ndarray:
    """Points fixed to a body, from its rest pose to its moved pose (rigid motion)."""
    (r0, t0), (r1, t1) = pose0, pose1
    return t1 + (np.asarray(points, dtype=float) - t0) @ r0 @ r1.T


def _spring(lower: np.ndarray, upper: np.ndarray, width: float, turns: int = 5) -> np.ndarray:
    """A zigzag from ``lower`` to ``upper`` (offset diagonally, seen in every view)."""
    s = np.linspace(0.0, 1.0, 2 * turns + 3)
    side = np.zeros_like(s)
    side[1:-1:2], side[2:-1:2] = width, -width
    side[1], side[-2] = 0.0, 0.0
    offset = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    return lower + s[:, None] * (upper - lower) + side[:, None] * offset


def _disc(hub: np.ndarray, radius: float, rotation: np.ndarray, n: int = 25) -> np.ndarray:
    """A wheel outline of ``radius`` around ``hub`` in the body's x-z plane."""
    a = np.linspace(0.0, 2.0 * np.pi, n)
    local = np.column_stack([np.cos(a), np.zeros(n), np.sin(a)]) * radius
    return hub + local @ rotation.T


def scene(lin: LinearModel, dq: np.ndarray | None = None) -> Scene:
    """The drawn parts of a model at a displacement of its free DOFs.

    Args:
        lin: The linear model (its spec and configuration).
        dq: Displacement of the free DOFs from the configuration [m, rad] (default 0: at
            rest). The prescribed body stays where the ground holds it.

    Returns:
        The scene in the ground frame. The bodies move rigidly with their joint frames
        (finite rotations, not the small-angle rule), so a pitch shape tilts the box.
    """
    rest, tool = frame_poses(lin)
    poses, tool = frame_poses(lin, dq) if dq is not None else (rest, tool)
    arm_names = ("platform",) + lin.spec.joint_names + ("tool",)
    plat = _body_joint(lin, "s")
    arm = np.array([poses[plat][1]] + [poses[n][1] for n in lin.spec.joint_names] + [tool])
    rest_arm = np.array([rest[plat][1]] + [rest[n][1] for n in lin.spec.joint_names])
    reach = max(float(np.ptp(rest_arm, axis=0).max()), 0.3)
    half, schematic = platform_half(lin.spec, reach)
    boxes = [Box("platform", poses[plat][1], poses[plat][0], half, schematic)]
    uns = _body_joint(lin, "u")
    half_u = half * np.array([1.0, 1.0, 1.0 / 3.0])
    if uns is not None:
        boxes.append(Box("unsprung", poses[uns][1], poses[uns][0], half_u, True))
    mounts = []
    if uns is not None:
        iso = lin.spec.isolator
        xyz = [m.xyz for m in iso.mounts] or [(0.0, 0.0, -half[2])]
        for x, y, z in xyz:
            top = rest[plat][1] + np.array([x, y, z])
            bottom = rest[uns][1] + np.array([x, y, half_u[2]])
            mounts.append(
                _spring(
                    _move(rest[uns], poses[uns], bottom),
                    _move(rest[plat], poses[plat], top),
                    0.08 * min(half[0], half[1]),
                )
            )
    carrier = uns if uns is not None else plat
    contacts, wheels = [], []
    radius = 0.3 * min(half[0], half[1])
    for wheel in lin.spec.platform.wheels:
        contact = rest[plat][1] + np.asarray(wheel.xyz, dtype=float)
        hub = contact + np.array([0.0, 0.0, radius])
        moved = _move(rest[carrier], poses[carrier], np.vstack([contact, hub]))
        contacts.append(moved[0])
        wheels.append(_disc(moved[1], radius, poses[carrier][0]))
    return Scene(
        arm=arm,
        arm_names=arm_names,
        boxes=tuple(boxes),
        mounts=tuple(mounts),
        wheels=tuple(wheels),
        contacts=np.array(contacts).reshape(-1, 3),
    )


def mode_scene(modes, index: int, amount: float) -> Scene:
    """The scene of mode ``index`` (0-based) displaced by ``amount`` times its shape.

    Args:
        modes: :class:`platvib.analysis.modes.Modes`.
        index: The mode, 0-based.
        amount: Multiplier of the mass-normalised shape (0: at rest).
    """
    return scene(modes.linear, amount * modes.shapes[:, index])


def auto_scale(modes, index: int, share: float = 0.15) -> float:
    """A multiplier of a mass-normalised shape: its largest drawn motion is ``share`` of the size.

    Args:
        modes: :class:`platvib.analysis.modes.Modes`.
        index: The mode, 0-based.
        share: Largest point motion over the size of the drawing at rest.
    """
    rest = mode_scene(modes, index, 0.0).points()
    probe = 1e-4
    moved = mode_scene(modes, index, probe).points()
    size = max(float(np.nanmax(np.ptp(rest, axis=0))), 0.3)
    motion = float(np.nanmax(np.abs(moved - rest))) / probe
    return share * size / motion if motion > 0 else 1.0
