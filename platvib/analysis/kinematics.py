"""Kinematics of a linearised configuration: where the joint frames and the tool are."""

from __future__ import annotations

import numpy as np

from platvib.analysis.linear import LinearModel

__all__ = ["chain_points"]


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
    pts = [np.array(data.oMi[i].translation) for i in range(1, rb.model.njoints)]
    pts.append(np.array(data.oMf[rb.tool_frame].translation))
    return rb.dof_names + ("tool",), np.array(pts)
