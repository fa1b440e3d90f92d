"""Kinematics of a linearised configuration: where the joint frames and the tool are."""

from __future__ import annotations

import numpy as np

from platvib.analysis.linear import LinearModel

__all__ = ["chain_points", "frame_poses"]


def frame_poses(
    lin: LinearModel, dq: np.ndarray | None = None, *, x: float = 0.0
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """Ground-frame poses of the chain's joint frames, and the tool point.

    Args:
        lin: The linear model (its spec and configuration).
        dq: Displacement of the free DOFs from the configuration [m, rad] (default 0).
        x: Displacement of the prescribed input DOF [m] (ignored under a tyre).

    Returns:
        ``(poses, tool)``: per DOF name its frame's ``(rotation 3x3, position [m])``, and
        the tool point [m].
    """
    import pinocchio as pin

    from platvib.model.multibody import build

    rb = build(lin.spec)
    data = rb.model.createData()
    q = rb.q_full([lin.q[name] for name in lin.spec.joint_names])
    if dq is not None:
        free = [lin.dof_names.index(n) for n in lin.free_names]
        q[free] += np.asarray(dq, dtype=float)
    if lin.input_name in lin.dof_names:
        q[lin.dof_names.index(lin.input_name)] += x
    pin.framesForwardKinematics(rb.model, data, q)
    poses = {
        name: (np.array(data.oMi[i].rotation), np.array(data.oMi[i].translation))
        for i, name in enumerate(rb.dof_names, start=1)
    }
    return poses, np.array(data.oMf[rb.tool_frame].translation)


def chain_points(
    lin: LinearModel, dq: np.ndarray | None = None, *, x: float = 0.0
) -> tuple[tuple[str, ...], np.ndarray]:
    """Ground-frame positions of the chain's joint frames and the tool (for stick figures).

    Args:
        lin: The linear model (its spec and configuration).
        dq: Displacement of the free DOFs from the configuration [m, rad] (default 0).
        x: Displacement of the prescribed input DOF [m] (ignored under a tyre).

    Returns:
        ``(names, points)``: the DOF names followed by ``"tool"``, and their ``(n+1, 3)``
        positions [m].
    """
    poses, tool = frame_poses(lin, dq, x=x)
    names = tuple(poses)
    return names + ("tool",), np.array([poses[n][1] for n in names] + [tool])
