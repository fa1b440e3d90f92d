"""The nonlinear dynamics of the robot while the platform drives (prescribed planar motion).

The chain is mounted on a virtual planar joint (x, y, yaw: the same Pinocchio model as
:mod:`platvib.analysis.platform_input`) whose motion is prescribed by the drive profile;
the prescribed chain DOFs follow the level ground (a heave platform). The free DOFs obey
the full rigid-body equations (CRBA and the nonlinear effects by RNEA, gravity, Coriolis
and the centrifugal load of a yaw rate included)::

    M_ff q_f'' = g0_f - K_s (q_f - q0_f) - C q_f' - (h(q, v) + M_fb a_b)_f

with the servo and isolator preload ``g0 = g(q0)`` holding the analysed pose at rest, the
spring and damping matrices of the linear model, and ``a_b`` the planar joint's acceleration
(its velocity is in the platform's own axes: ``v = R^T v_world``, ``v' = R^T a_world - w J v``).
With a joint trajectory (``trajectory``: :class:`~platvib.apps.simulate.moving.
JointTrajectory`, the arm moving during the drive) the joint servos follow the C2 reference
``q_r(t)`` as in :class:`~platvib.apps.simulate.moving.MovingArm`: the arm joints' preload is
the inverse-dynamics feedforward ``RNEA(q_r, q_r', q_r'')`` of the reference with the platform
at rest, the springs and dampers act on ``q - q_r``, and the state is the deviation from the
reference; the tool's deviation is then measured from its rest path, the tool of the
reference configuration (the joints exactly on ``q_r(t)``, the platform DOFs at the pose) in
the platform's frame. Once the drive and the arm's motion end that path is the final pose's
rest position (the feedforward is then that pose's gravity), so the residual after the move
is the tool's deviation from where it will come to rest.
Integrated by ``scipy.integrate.solve_ivp`` (BDF, the linear model's first-order matrix as
Jacobian: the stiff wrist mode sets no step limit). Output: the tool's deviation from its
rest position in the platform's frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from platvib.analysis.linear import LinearModel
from platvib.analysis.platform_input import axis_index
from platvib.errors import ArgumentError

__all__ = ["DriveSimulation", "simulate_drive"]


@dataclass(frozen=True)
class DriveSimulation:
    """A nonlinear drive simulation.

    Attributes:
        time_s: Sample times [s].
        tool_deviation: Tool deviation in the platform frame (3 x len(time_s)) [m].
        free_deviation: Free-DOF deviations from the pose (n x len(time_s)) [m or rad].
    """

    time_s: np.ndarray
    tool_deviation: np.ndarray
    free_deviation: np.ndarray


def _kinematics(profile, t: float, v: np.ndarray, x: np.ndarray) -> tuple[float, float, float]:
    """Position, velocity and acceleration of a piecewise-linear acceleration profile at t
    (``v``, ``x``: :meth:`Profile.integrals`)."""
    times, acc = profile.time_s, profile.acceleration
    if t >= times[-1]:
        return float(x[-1] + v[-1] * (t - times[-1])), float(v[-1]), 0.0
    k = max(int(np.searchsorted(times, t, side="right")) - 1, 0)
    h = times[k + 1] - times[k]
    slope = (acc[k + 1] - acc[k]) / h if h > 0 else 0.0
    tau = t - times[k]
    a = acc[k] + slope * tau
    return (
        float(x[k] + v[k] * tau + acc[k] * tau**2 / 2 + slope * tau**3 / 6),
        float(v[k] + acc[k] * tau + slope * tau**2 / 2),
        float(a),
    )


class _Drive:
    """The planar-base model of a linear model's spec, its pose, preload and springs, and the
    free DOFs' equations of motion under a prescribed drive."""

    def __init__(self, lin: LinearModel, axis: str, profile, trajectory=None) -> None:
        import pinocchio as pin

        from platvib.analysis.platform_input import _planar

        self.pin = pin
        self.col = axis_index(axis)
        self.profile = profile
        rb, model, _ = _planar(lin.spec)
        self.model = model = model.copy()
        model.gravity.linear = np.array([0.0, 0.0, -lin.spec.gravity])
        self.data = data = model.createData()
        q_arm = [lin.q[n] for n in lin.spec.joint_names]
        self.q0 = np.concatenate([[0.0, 0.0, 1.0, 0.0], rb.q_full(q_arm)])
        self.free = np.array([3 + lin.dof_names.index(n) for n in lin.free_names])
        self.n = self.free.size
        self.g0 = pin.computeGeneralizedGravity(model, data, self.q0)[self.free].copy()
        self.k_s, self.c_f = lin.K_spring, lin.C
        self.tool = model.getFrameId("tool")
        pin.framesForwardKinematics(model, data, self.q0)
        self.tool_rest = data.oMf[self.tool].translation.copy()
        self.v_knots, self.x_knots = profile.integrals()
        self.ff = np.ix_(self.free, self.free)
        self.trajectory = trajectory
        if trajectory is not None:
            joints = lin.spec.joint_names
            if len(trajectory.q_start) != len(joints):
                raise ArgumentError(
                    f"the trajectory has {len(trajectory.q_start)} joints, the model {len(joints)}",
                    field="move_to",
                )
            if not set(joints) <= set(lin.free_names):
                raise ArgumentError("every arm joint must be free to move", field="move_to")
            if not np.allclose(trajectory.q_start, q_arm, rtol=0.0, atol=1e-12):
                raise ArgumentError("the trajectory must start at the analysed pose", "move_to")
            self.arm_v = np.array([3 + lin.dof_names.index(j) for j in joints])
            self.arm_z = np.array([lin.free_names.index(j) for j in joints])

    def reference(self, t: float):
        """The reference configuration, velocity and acceleration (planar base at rest at
        the origin) and the servo preload on the free DOFs at t."""
        q, v, a = self.q0.copy(), np.zeros(self.model.nv), np.zeros(self.model.nv)
        if self.trajectory is None:
            return q, v, a, self.g0
        q_r, v_r, a_r = (x[0] for x in self.trajectory(t))
        q[self.arm_v + 1], v[self.arm_v], a[self.arm_v] = q_r, v_r, a_r
        tau = self.g0.copy()
        tau[self.arm_z] = self.pin.rnea(self.model, self.data, q, v, a)[self.arm_v]
        return q, v, a, tau

    def state(self, t: float, z: np.ndarray):
        """Configuration, velocity, known (base) acceleration, world pose, ``R^T`` at t."""
        pos, vel, acc = _kinematics(self.profile, t, self.v_knots, self.x_knots)
        xw, vw, aw = np.zeros(3), np.zeros(3), np.zeros(3)  # x, y, yaw in the world
        xw[self.col], vw[self.col], aw[self.col] = pos, vel, acc
        c, s = np.cos(xw[2]), np.sin(xw[2])
        rt = np.array([[c, s], [-s, c]])  # R^T
        v_loc = np.concatenate([rt @ vw[:2], [vw[2]]])
        jv = np.array([-v_loc[1], v_loc[0]])
        a_loc = np.concatenate([rt @ aw[:2] - vw[2] * jv, [aw[2]]])
        n, free = self.n, self.free
        q, v, a_known, tau = self.reference(t)
        q[:4] = [xw[0], xw[1], c, s]
        q[free + 1] += z[:n]  # configuration: 4 planar entries, velocity: 3
        v[:3] = v_loc
        v[free] += z[n:]
        a_known[:3] = a_loc
        return q, v, a_known, xw, rt, tau

    def rhs(self, t: float, z: np.ndarray) -> np.ndarray:
        """``z'`` of the free DOFs' deviations and velocities."""
        pin, n = self.pin, self.n
        q, v, a_known, _, _, tau = self.state(t, z)
        m = pin.crba(self.model, self.data, q)[self.ff]  # upper triangle filled: mirror it
        m = np.triu(m) + np.triu(m, 1).T
        # RNEA with the free deviation accelerations 0 (the reference's in a_known):
        # h + M a_known over every DOF
        bias = pin.rnea(self.model, self.data, q, v, a_known)[self.free]
        force = tau - self.k_s @ z[:n] - self.c_f @ z[n:] - bias
        return np.concatenate([z[n:], np.linalg.solve(m, force)])

    def tool_deviation(self, t: float, z: np.ndarray) -> np.ndarray:
        """The tool's deviation from its rest path (the reference's tool), platform frame [m]."""
        q, _, _, xw, rt, _ = self.state(t, z)
        self.pin.framesForwardKinematics(self.model, self.data, q)
        p = self.data.oMf[self.tool].translation
        dev = np.concatenate([rt @ (p[:2] - xw[:2]), [p[2]]])
        if self.trajectory is None:
            return dev - self.tool_rest
        self.pin.framesForwardKinematics(self.model, self.data, self.reference(t)[0])
        return dev - self.data.oMf[self.tool].translation


def simulate_drive(
    lin: LinearModel,
    axis: str,
    profile,
    times_s: np.ndarray,
    *,
    rtol: float = 1e-6,
    atol: float = 1e-10,
    trajectory=None,
) -> DriveSimulation:
    """Simulate the nonlinear dynamics while the platform follows ``profile`` along ``axis``.

    Args:
        lin: The linear model at the pose (its springs, damping and pose).
        axis: ``x``, ``y`` or ``yaw``.
        profile: The platform's acceleration (:class:`~platvib.apps.move.profiles.Profile`).
        times_s: Output times [s], ascending from 0.
        rtol: Relative tolerance of the integrator.
        atol: Absolute tolerance [m, rad; m/s, rad/s] (the deviations are small: 1e-10 keeps
            them to about 1e-6 relative without resolving the stiff wrist mode's ringing).
        trajectory: The arm's joint reference during the drive
            (:class:`~platvib.apps.simulate.moving.JointTrajectory`, starting at the pose of
            ``lin``), or None (the arm holds the pose). ``free_deviation`` is then the
            deviation from the reference, ``tool_deviation`` from the rest path.

    Raises:
        ArgumentError: a rocking platform (its mounts' geometry is not modelled here); a
            trajectory that does not fit the model or does not start at the pose.
    """
    from scipy.integrate import solve_ivp

    from platvib.analysis.statespace import first_order

    if lin.spec.platform.rocking:
        raise ArgumentError(
            "the nonlinear drive simulation covers heave platforms only", field="simulate"
        )
    drive = _Drive(lin, axis, profile, trajectory)
    n = drive.n
    jac = first_order(lin.M, lin.C, lin.K)
    arm = (
        []
        if trajectory is None
        else [trajectory.start_s, trajectory.start_s + trajectory.duration_s]
    )
    knots = np.unique(np.concatenate([profile.time_s, arm, [times_s[-1]]]))
    knots = knots[knots >= 0.0]
    knots = knots[knots <= times_s[-1]]
    z = np.zeros(2 * n)
    out_z = np.zeros((2 * n, times_s.size))
    for t0, t1 in zip(knots[:-1], knots[1:]):  # segment by segment: the input is smooth in each
        if t1 <= t0:
            continue
        sel = (times_s >= t0) & (times_s < t1)
        t_eval = np.append(times_s[sel], t1)
        sol = solve_ivp(
            drive.rhs, (t0, t1), z, method="BDF", jac=jac, rtol=rtol, atol=atol, t_eval=t_eval
        )
        if not sol.success:
            raise RuntimeError(f"internal: the drive simulation failed ({sol.message})")
        out_z[:, sel] = sol.y[:, :-1]
        z = sol.y[:, -1]
        out_z[:, times_s == t1] = z[:, None]
    tool_dev = np.column_stack(
        [drive.tool_deviation(float(t), out_z[:, k]) for k, t in enumerate(times_s)]
    )
    return DriveSimulation(time_s=times_s, tool_deviation=tool_dev, free_deviation=out_z[:n])
