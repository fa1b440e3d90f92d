"""The nonlinear dynamics of the arm moving along a joint trajectory.

The servos drive the elastic joints along a reference ``q_r(t)`` (a C2 trajectory,
:class:`JointTrajectory`): each joint is a spring and damper about its reference, with a
feedforward torque, so the free DOFs obey (Pinocchio's RNEA and CRBA on the full
configuration)::

    M(q) q'' + h(q, q') = tau_ff(t) - K_s (q - q_r) - C (q' - q_r') + b_k x + b_c x' + G f

with ``q_r`` the reference on the arm joints and the analysed configuration's values on
the platform DOFs. ``tau_ff`` is the platform's constant preload of :class:`Simulator`
(the isolator carries the weight) and, on the arm joints, the torque the reference needs
with the platform at rest: ``RNEA(q_r, q_r', q_r'')`` (``"inverse-dynamics"``, the
default) or only its gravity ``g(q_r)`` (``"gravity"``). The arm's own inertial and
Coriolis forces of the motion therefore act on the platform, and the static equilibrium
(gravity) changes along the path; with a constant reference the dynamics are those of
:class:`Simulator` exactly.

The state is the deviation from the reference, ``z = (q_f - q_r,f, q_f' - q_r,f')``, small
while the joints follow: the closed-loop integrator of :mod:`platvib.apps.control.motion`
takes the linear model at the current configuration as the exact part and this module's
acceleration minus it as the remainder.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from platvib.apps.simulate.dynamics import Simulator
from platvib.errors import ArgumentError, UnstableError

__all__ = ["FEEDFORWARDS", "JointTrajectory", "MovingArm"]

#: Feedforward torques of the joint servos.
FEEDFORWARDS = ("inverse-dynamics", "gravity")


@dataclass(frozen=True)
class JointTrajectory:
    """A C2 point-to-point joint trajectory (the quintic ``10 s^3 - 15 s^4 + 6 s^5``).

    Velocity and acceleration are zero at both ends; before ``start_s`` the reference is
    ``q_start``, after ``start_s + duration_s`` it is ``q_end``.

    Attributes:
        q_start: First arm configuration [rad or m], one value per joint.
        q_end: Last arm configuration [rad or m].
        duration_s: Time of the motion [s].
        start_s: Start of the motion [s].
    """

    q_start: tuple[float, ...]
    q_end: tuple[float, ...]
    duration_s: float
    start_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "q_start", tuple(float(v) for v in self.q_start))
        object.__setattr__(self, "q_end", tuple(float(v) for v in self.q_end))
        if len(self.q_start) != len(self.q_end):
            raise ArgumentError("q_start and q_end need one value per joint", field="q_end")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ArgumentError(f"must be > 0 [s], got {self.duration_s!r}", field="duration_s")
        if not all(math.isfinite(v) for v in self.q_start + self.q_end + (self.start_s,)):
            raise ArgumentError("the trajectory must be finite", field="q_end")

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, q', q'')`` at the times ``t``, each ``(len(t), joints)`` [rad, rad/s, rad/s^2].

        Args:
            t: Times [s].
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        d = self.duration_s
        s = np.clip((t - self.start_s) / d, 0.0, 1.0)
        inside = ((t > self.start_s) & (t < self.start_s + d)).astype(float)
        r = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
        r1 = 30.0 * s * s * (1.0 - s) ** 2 / d * inside
        r2 = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / d**2 * inside
        q0, dq = np.array(self.q_start), np.array(self.q_end) - np.array(self.q_start)
        return q0 + r[:, None] * dq, r1[:, None] * dq, r2[:, None] * dq


@dataclass(frozen=True, eq=False)
class Reference:
    """The reference along a run, on the full Pinocchio vectors, one row per sample.

    Attributes:
        q: Full configuration of the reference (platform DOFs at the analysed values).
        v: Its velocity.
        a_free: Its acceleration on the free DOFs.
        tau: Feedforward plus preload on the free DOFs [N, N m].
    """

    q: np.ndarray
    v: np.ndarray
    a_free: np.ndarray
    tau: np.ndarray


class MovingArm:
    """The nonlinear dynamics of :class:`Simulator` with the joints following ``q_r(t)``.

    Args:
        sim: The simulator at the trajectory's first configuration (its springs, preload,
            mounts, model).
        trajectory: The joint reference.
        feedforward: ``"inverse-dynamics"`` or ``"gravity"`` (module docstring).
    """

    def __init__(
        self, sim: Simulator, trajectory: JointTrajectory, feedforward: str = FEEDFORWARDS[0]
    ):
        if feedforward not in FEEDFORWARDS:
            raise ArgumentError(
                f"unknown feedforward {feedforward!r} (valid: {', '.join(FEEDFORWARDS)})",
                field="feedforward",
            )
        lin = sim.lin
        joints = lin.spec.joint_names
        if len(trajectory.q_start) != len(joints):
            raise ArgumentError(
                f"the trajectory has {len(trajectory.q_start)} joints, the model {len(joints)}",
                field="q_start",
            )
        if not set(joints) <= set(lin.free_names):
            raise ArgumentError("every arm joint must be free to follow a trajectory", field="q")
        self.sim, self.trajectory, self.feedforward = sim, trajectory, feedforward
        self.n = sim.n
        names = lin.dof_names
        self.arm_full = np.array([names.index(j) for j in joints], dtype=int)
        self.arm_free = np.array([lin.free_names.index(j) for j in joints], dtype=int)
        self._q, self._v, self._a = (np.zeros(sim.model.nv) for _ in range(3))

    def reference(self, t: np.ndarray) -> Reference:
        """The reference and the feedforward at the times ``t`` (one row each).

        Args:
            t: Times [s].
        """
        pin, sim = self.sim._pin, self.sim
        q_arm, v_arm, a_arm = self.trajectory(t)
        count = q_arm.shape[0]
        q = np.tile(sim.q0, (count, 1))
        q[:, self.arm_full] = q_arm
        v = np.zeros_like(q)
        v[:, self.arm_full] = v_arm
        a_full = np.zeros_like(q)
        a_full[:, self.arm_full] = a_arm
        tau = np.tile(sim.tau0, (count, 1))
        zero = np.zeros(sim.model.nv)
        for i in range(count):
            if self.feedforward == "gravity":
                ff = pin.rnea(sim.model, sim.data, q[i], zero, zero)
            else:
                ff = pin.rnea(sim.model, sim.data, q[i], v[i], a_full[i])
            tau[i, self.arm_free] = np.asarray(ff)[self.arm_full]
        return Reference(q, v, a_full[:, sim.free], tau)

    def acceleration(
        self,
        z: np.ndarray,
        u: np.ndarray,
        ref: Reference,
        k: int,
        force: np.ndarray | None = None,
        damping: np.ndarray | None = None,
    ) -> np.ndarray:
        """``z''`` (deviation accelerations of the free DOFs) of the nonlinear dynamics.

        Args:
            z: State ``(q_f - q_r,f, q_f' - q_r,f')``.
            u: Ground input ``(x, x', x'')`` [m, m/s, m/s^2].
            ref: The reference (:meth:`reference`).
            k: Row of ``ref`` (the sample).
            force: Extra generalised force on the free DOFs [N, N m] (actuators, probes).
            damping: Damping matrix of the free DOFs at this time (default the simulator's).
        """
        sim, pin, n = self.sim, self.sim._pin, self.n
        q, v, acc = self._q, self._v, self._a
        q[:] = ref.q[k]
        q[sim._fidx] += z[:n]
        v[:] = ref.v[k]
        v[sim._fidx] += z[n:]
        acc[:] = 0.0
        if sim.prescribed is not None:
            q[sim.prescribed] += sim.input_shape * u[0]
            v[sim.prescribed] = sim.input_shape * u[1]
            acc[sim.prescribed] = sim.input_shape * u[2]
        h = pin.rnea(sim.model, sim.data, q, v, acc)
        mff = pin.crba(sim.model, sim.data, q)[sim._ixff]
        c = sim.C if damping is None else damping
        rhs = (
            ref.tau[k]
            - sim.K_spring @ z[:n]
            - c @ z[n:]
            + sim.bk_spring * u[0]
            + sim.bc_spring * u[1]
            - h[sim._fidx]
        )
        if sim.springs is not None:
            rhs = rhs + sim.springs.force(q, u[0])[sim._fidx]
        if force is not None:
            rhs = rhs + force
        _, qdd, info = sim._posv(mff, rhs, lower=0)
        if info != 0:
            raise UnstableError(
                f"mass matrix not positive definite (LAPACK info {info})", field="model"
            )
        return qdd - ref.a_free[k]

    def tool(self, z: np.ndarray, u: np.ndarray, ref: Reference, k: int) -> np.ndarray:
        """Tool point in the ground frame, minus its position at the first configuration [m].

        Args:
            z: State.
            u: Ground input.
            ref: The reference.
            k: Row of ``ref``.
        """
        sim, pin, n = self.sim, self.sim._pin, self.n
        q = self._q
        q[:] = ref.q[k]
        q[sim._fidx] += z[:n]
        if sim.prescribed is not None:
            q[sim.prescribed] += sim.input_shape * u[0]
        pin.framesForwardKinematics(sim.model, sim.data, q)
        return np.array(sim.data.oMf[sim.tool_frame].translation) - sim.tool0

    def reference_tool(self, ref: Reference, rows: Sequence[int] | None = None) -> np.ndarray:
        """Tool path of the reference on a still floor (the rigid-body motion) [m], ``(k, 3)``.

        Args:
            ref: The reference.
            rows: Rows of ``ref`` (default all).
        """
        rows = range(ref.q.shape[0]) if rows is None else rows
        zero = np.zeros(2 * self.n)
        return np.array([self.tool(zero, np.zeros(3), ref, k) for k in rows])
