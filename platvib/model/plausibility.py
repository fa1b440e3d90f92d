"""Plausibility of a URDF's inertial data: warnings for legal but implausible links.

No mesh is read: a link's size comes from its joints and its primitive shapes. Every pass
is linear in the number of points, or O(n log n) (the convex hull), never pairwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from platvib.model.urdfread import UrdfTree

__all__ = ["COM_FACTOR", "GYRATION_FACTOR", "SPAN_EXACT_POINTS", "suspicious_data"]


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

    Args:
        tree: The parsed URDF (links, joints, shapes).
        link_names: Check only these links (default: every link with mass).

    Returns:
        One warning line per implausible link.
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
        span = _span(pts_arr)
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


#: Largest point set whose span :func:`_span` computes by all pairs (in blocks).
SPAN_EXACT_POINTS = 4096


def _span(points) -> float:
    """Largest distance between two of ``points`` (n, 3), in O(n log n) time and O(n) memory.

    The two farthest points are vertices of the convex hull, so only the hull's vertices are
    compared, pair by pair in blocks of rows (no n x n matrix). A hull with more than
    :data:`SPAN_EXACT_POINTS` vertices (points on a sphere) gives the upper bound ``2 max |p -
    centroid|`` instead: the span only decides a warning (a CoM far from its link), and a
    larger span errs towards silence, never towards a false alarm.
    """
    import numpy as np

    pts = np.asarray(points, dtype=float)
    if len(pts) > 16:
        from scipy.spatial import ConvexHull, QhullError

        try:
            pts = pts[ConvexHull(pts, qhull_options="QJ").vertices]
        except (QhullError, ValueError):  # all points (nearly) equal: the span is ~0 anyway
            pass
    if len(pts) > SPAN_EXACT_POINTS:
        return float(2.0 * np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
    best = 0.0
    for i in range(0, len(pts), 256):
        block = np.linalg.norm(pts[i : i + 256, None] - pts[None], axis=2)
        best = max(best, float(block.max()))
    return best
