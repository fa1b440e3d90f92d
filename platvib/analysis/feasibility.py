"""Poses the robot can take: above the floor, out of its platform and of itself, in range.

One check for every command that draws poses (``identify --design`` candidates, ``sweep
--samples --feasible``), vectorised over the poses. The geometry is the model's own, with the
simplest volumes that do not understate it:

- The arm is a chain of capsules of radius ``link_radius`` (default :data:`LINK_RADIUS`; a
  model file gives no link geometry) around the segments between consecutive joint origins,
  the last one ending at the tool point; joint origins come from the kinematic chain
  (Pinocchio forward kinematics at rest platform DOFs).
- The floor is the plane ``z = 0`` of the ground frame (with wheels, the lowest wheel
  contact): every capsule stays at least its radius above it.
- The platform is its box (``[platform] size`` about the platform's CoM frame; without a
  size the schematic box of :mod:`platvib.analysis.geometry`, and ``schematic`` says so).
  The arm stands on it at its mount point: when the mount lies inside the box (a model that
  mounts the arm at the platform's CoM), the solid part is taken to end at the mount's
  height, else no pose would be free, and a note says so. Segments fixed to the platform
  (both ends independent of the joints: the mount column) are part of it and not checked.
- Self-collision: capsules of segments that are not neighbours in the chain must not
  overlap; a pair joined by segments shorter in total than a diameter (a compact wrist) is
  treated as neighbours.
- Joint values within the model's ranges.

Distances are exact: segment to segment by the closest-point formula, segment to box by a
golden-section search of the (convex) distance along the segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.analysis.geometry import platform_half
from platvib.analysis.peaks import golden_minimum
from platvib.errors import ArgumentError, DataError

__all__ = ["LINK_RADIUS", "Feasibility", "arm_points", "check_poses", "draw_feasible"]

#: Default capsule radius of a link [m] (no link geometry in a model file).
LINK_RADIUS = 0.03
#: Poses per chunk of the vectorised distance work (bounds the temporary memory).
_CHUNK = 20000


@dataclass(frozen=True, eq=False)
class Feasibility:
    """Which poses the robot can take, and why not.

    Attributes:
        feasible: Per pose: every check passed.
        below_floor: A capsule reaches below the floor.
        in_platform: A capsule enters the platform box.
        self_collision: Two non-neighbouring capsules overlap.
        out_of_range: A joint value is outside its range.
        floor_clearance: Smallest capsule clearance above the floor per pose [m].
        platform_clearance: Smallest capsule clearance from the platform box [m].
        self_clearance: Smallest clearance between non-neighbouring capsules [m] (inf: none).
        link_radius: The capsule radius used [m].
        schematic: The platform box is schematic (the model gives no size).
        notes: How the model's geometry was read (mount inside the box, ...).
    """

    feasible: np.ndarray
    below_floor: np.ndarray
    in_platform: np.ndarray
    self_collision: np.ndarray
    out_of_range: np.ndarray
    floor_clearance: np.ndarray
    platform_clearance: np.ndarray
    self_clearance: np.ndarray
    link_radius: float
    schematic: bool
    notes: tuple[str, ...] = ()

    def summary(self) -> str:
        """One line: how many poses failed which check."""
        n = len(self.feasible)
        parts = [
            f"{int(a.sum())} {what}"
            for a, what in (
                (self.below_floor, "below the floor"),
                (self.in_platform, "in the platform"),
                (self.self_collision, "in self-collision"),
                (self.out_of_range, "out of the joint ranges"),
            )
            if a.any()
        ]
        bad = n - int(self.feasible.sum())
        return f"{bad} of {n} poses infeasible" + (f" ({', '.join(parts)})" if parts else "")


def arm_points(spec, poses: np.ndarray) -> np.ndarray:
    """Ground-frame joint origins and the tool point of each pose, platform at rest.

    Args:
        spec: The model.
        poses: Joint values ``(N, n_joints)`` [rad or m].

    Returns:
        ``(N, n_joints + 1, 3)`` [m]: the joint origins in chain order, then the tool.
    """
    import pinocchio as pin

    from platvib.model.multibody import build

    rb = build(spec)
    data = rb.model.createData()
    idx = [rb.dof_names.index(j) + 1 for j in spec.joint_names]
    out = np.empty((len(poses), len(idx) + 1, 3))
    for k, q_arm in enumerate(poses):
        q = rb.q_full(q_arm)
        pin.framesForwardKinematics(rb.model, data, q)
        for i, j in enumerate(idx):
            out[k, i] = data.oMi[j].translation
        out[k, -1] = data.oMf[rb.tool_frame].translation
    return out


def _platform_frame(spec) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and centre of the platform's CoM frame at rest (rest platform DOFs)."""
    import pinocchio as pin

    from platvib.model.multibody import build

    rb = build(spec)
    data = rb.model.createData()
    name = "roll_s" if spec.platform.rocking else "z_s"
    if name not in rb.dof_names:
        name = "z_s" if "z_s" in rb.dof_names else rb.dof_names[0]
    pin.framesForwardKinematics(rb.model, data, rb.q_full(np.zeros(len(spec.joint_names))))
    m = data.oMi[rb.dof_names.index(name) + 1]
    return np.array(m.rotation), np.array(m.translation)


def _segment_distance(p1, q1, p2, q2) -> np.ndarray:
    """Distance between segments ``p1 q1`` and ``p2 q2`` (arrays ``(..., 3)``), exact.

    The closest-point computation of Ericson, Real-Time Collision Detection, 5.1.9.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    f = np.sum(d2 * r, -1)
    c = np.sum(d1 * r, -1)
    b = np.sum(d1 * d2, -1)
    pa, pe = a > 1e-24, e > 1e-24
    sa, se = np.where(pa, a, 1.0), np.where(pe, e, 1.0)
    denom = a * e - b * b
    general = denom > 1e-12 * np.where(pa & pe, a * e, 1.0)
    s = np.where(general, np.clip((b * f - c * e) / np.where(general, denom, 1.0), 0, 1), 0.0)
    t = (b * s + f) / se
    t_c = np.clip(t, 0.0, 1.0)
    s = np.where(t != t_c, np.clip((t_c * b - c) / sa, 0.0, 1.0), s)
    # a point segment: s = 0 (first) or t = 0 with s the projection (second)
    s = np.where(pa, np.where(pe, s, np.clip(-c / sa, 0.0, 1.0)), 0.0)
    t_c = np.where(pe, np.where(pa, t_c, np.clip(f / se, 0.0, 1.0)), 0.0)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t_c[..., None] * d2
    return np.linalg.norm(c1 - c2, axis=-1)


def _box_distance(points, centre, rotation, lo, hi) -> np.ndarray:
    """Distance of points ``(..., 3)`` to the box ``lo <= x_local <= hi`` (0 inside)."""
    local = (points - centre) @ rotation
    gap = np.maximum(np.maximum(lo - local, local - hi), 0.0)
    return np.linalg.norm(gap, axis=-1)


def _segment_box_distance(p, q, centre, rotation, lo, hi, iterations: int = 60) -> np.ndarray:
    """Smallest distance of segments ``p q`` to a box: golden section of the convex distance
    along the segment (60 steps shrink the interval by 3e-13), endpoints included."""

    def dist(t):
        return _box_distance(p + t[..., None] * (q - p), centre, rotation, lo, hi)

    return golden_minimum(dist, p.shape[:-1], iterations)


def draw_feasible(spec, n: int, draw, batch, max_draws: int):
    """Rejection sampling: batches of ``draw(k)`` poses until ``n`` of them are feasible.

    The one loop of every feasible draw (the random sweep's ``feasible=True``, the
    identification design's candidates); the callers give the distribution, the batch sizes
    and the budget, and word the refusal.

    Args:
        spec: The model.
        n: Feasible poses wanted.
        draw: ``draw(k) -> (k, n_joints)`` poses [rad or m].
        batch: ``batch(need, rate, drawn) -> k``, the next batch's size: ``need`` feasible
            poses still wanted, ``rate`` the last batch's feasible fraction (None before the
            first), ``drawn`` the poses drawn so far.
        max_draws: No batch starts once this many poses are drawn.

    Returns:
        ``(poses, drawn, notes)``: the first ``n`` feasible poses (fewer when the budget ran
        out), the poses drawn and :attr:`Feasibility.notes` of the last batch.
    """
    kept, drawn, notes, rate = [], 0, (), None
    got = 0
    while got < n and drawn < max_draws:
        q = np.asarray(draw(batch(n - got, rate, drawn)), dtype=float)
        res = check_poses(spec, q)
        kept.append(q[res.feasible])
        drawn += len(q)
        got += int(res.feasible.sum())
        notes, rate = res.notes, float(res.feasible.mean())
    poses = np.vstack(kept)[:n] if kept else np.zeros((0, len(spec.joint_names)))
    return poses, drawn, notes


def check_poses(
    spec, poses, *, link_radius: float = LINK_RADIUS, clearance: float = 0.0
) -> Feasibility:
    """Check poses against the floor, the platform box, self-collision and the joint ranges.

    Args:
        spec: The model.
        poses: Joint values ``(N, n_joints)`` [rad or m].
        link_radius: Capsule radius of every link [m].
        clearance: Extra margin every distance must keep [m].

    Returns:
        The verdict per pose, with the clearances behind it.

    Raises:
        ArgumentError: a non-positive radius or negative clearance.
        DataError: poses of the wrong shape or not finite.
    """
    if not (math.isfinite(link_radius) and link_radius > 0):
        raise ArgumentError(f"must be positive, got {link_radius}", field="link_radius")
    if not (math.isfinite(clearance) and clearance >= 0):
        raise ArgumentError(f"must be non-negative, got {clearance}", field="clearance")
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    n_j = len(spec.joint_names)
    if poses.ndim != 2 or poses.shape[1] != n_j or not np.all(np.isfinite(poses)):
        raise DataError(f"poses must be finite, {n_j} joint values each", field="poses")
    lo, hi = np.array([spec.joint_range(j) for j in spec.joint_names]).T
    out_of_range = np.any((poses < lo - 1e-12) | (poses > hi + 1e-12), axis=1)
    (rot, centre, box_lo, box_hi), floor, seg_fixed, pairs, notes, schematic = _geometry(
        spec, lo, hi, link_radius
    )
    n = len(poses)
    fc, pc, sc = np.empty(n), np.empty(n), np.full(n, np.inf)
    checked = np.flatnonzero(~seg_fixed)
    for start in range(0, n, _CHUNK):
        part = slice(start, min(n, start + _CHUNK))
        pts = arm_points(spec, poses[part])
        fc[part] = pts[:, :, 2].min(axis=1) - floor - link_radius
        if checked.size:
            d = _segment_box_distance(
                pts[:, checked], pts[:, checked + 1], centre, rot, box_lo, box_hi
            )
            pc[part] = d.min(axis=1) - link_radius
        else:
            pc[part] = np.inf
        if pairs:
            i, j = np.array(pairs).T
            d = _segment_distance(pts[:, i], pts[:, i + 1], pts[:, j], pts[:, j + 1])
            sc[part] = d.min(axis=1) - 2 * link_radius
    below, inside, self_hit = fc < clearance, pc < clearance, sc < clearance
    return Feasibility(
        feasible=~(below | inside | self_hit | out_of_range),
        below_floor=below,
        in_platform=inside,
        self_collision=self_hit,
        out_of_range=out_of_range,
        floor_clearance=fc,
        platform_clearance=pc,
        self_clearance=sc,
        link_radius=float(link_radius),
        schematic=schematic,
        notes=tuple(notes),
    )


def _geometry(spec, lo, hi, link_radius):
    """The platform box (frame and extent), the floor height, the fixed segments, the
    segment pairs checked for self-collision, the notes and whether the box is schematic."""
    n_j = len(spec.joint_names)
    fixed = _fixed_points(spec, lo, hi)
    rot, centre = _platform_frame(spec)
    rest = arm_points(spec, np.zeros((1, n_j)))[0]
    reach = max(float(np.ptp(rest, axis=0).max()), 0.3)
    half, schematic = platform_half(spec, reach)
    box_lo, box_hi = -half, half.copy()
    notes = []
    mount_z = float(((rest[0] - centre) @ rot)[2])
    if mount_z < half[2]:
        box_hi[2] = max(mount_z, -half[2])
        notes.append(
            f"the arm's mount lies {1e3 * (half[2] - mount_z):.4g} mm below the top of the "
            "platform box: the box is taken to end at the mount's height"
        )
    if schematic:
        notes.append("the model gives no [platform] size: the platform box is schematic")
    floor = 0.0
    if spec.platform.wheels:
        contacts = centre + np.asarray([w.xyz for w in spec.platform.wheels], dtype=float)
        floor = float(contacts[:, 2].min())
    n_seg = n_j
    seg_fixed = fixed[:-1] & fixed[1:]
    seg_len = np.linalg.norm(np.diff(rest, axis=0), axis=1)
    pairs = [
        (i, j)
        for i in range(n_seg)
        for j in range(i + 2, n_seg)
        if not (seg_fixed[i] and seg_fixed[j]) and seg_len[i + 1 : j].sum() > 2 * link_radius
    ]
    return (rot, centre, box_lo, box_hi), floor, seg_fixed, pairs, notes, schematic


def _fixed_points(spec, lo, hi) -> np.ndarray:
    """Per chain point: it does not move with the joints (fixed to the platform)."""
    rng = np.random.default_rng(12345)
    lo_f = np.where(np.isfinite(lo), lo, -math.pi)
    hi_f = np.where(np.isfinite(hi), hi, math.pi)
    probe = rng.uniform(lo_f, hi_f, size=(4, len(lo)))
    pts = arm_points(spec, np.vstack([np.zeros((1, len(lo))), probe]))
    return np.all(np.linalg.norm(pts - pts[:1], axis=2) < 1e-9, axis=0)
