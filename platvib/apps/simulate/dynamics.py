"""The nonlinear equations of motion (Pinocchio) and their time integration.

See :mod:`platvib.apps.simulate` for the equations and the integrator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from platvib.analysis.linear import TOOL_OUTPUTS, LinearModel
from platvib.analysis.statespace import first_order
from platvib.apps.simulate.inputs import check_positive
from platvib.apps.simulate.integrator import (
    INPUT_NODES,
    MAX_RUN_BYTES,
    bytes_per_step,
    phi_functions,
    weights,
)
from platvib.errors import ArgumentError, UnstableError

__all__ = ["Simulation", "Simulator"]


class _MountSprings:
    """The mounts and tyres of a rocking platform as nonlinear vertical springs.

    A mount joins the sprung body's point ``r_i`` (platform CoM frame) to the unsprung
    body's point that coincides with it in the analysed configuration; its length change
    is the vertical (ground-frame) distance of the two points,
    ``d_i = e(pitch_u, roll_u) . ((0, 0, z_s) + (R_s - I) r_i)`` with ``e`` the third row of
    ``R_u = Ry(pitch_u) Rx(roll_u)`` and ``R_s = Ry(pitch_s) Rx(roll_s)``. A tyre's length
    change is the height of its wheel point on the unsprung body over the ground,
    ``z_u + e . r_w - r_w,z - x``. Each spring carries its static load in the analysed
    configuration (:func:`platvib.model.platform.mount_loads`,
    :func:`~platvib.model.platform.tyre_loads`)
    and pushes with ``F - k d`` along ``grad d``: the linearisation is the mount and tyre
    stiffness plus their preload stiffness of :func:`platvib.model.platform.preload_stiffness`.
    """

    def __init__(self, spec, names: Sequence[str], gravity: np.ndarray):
        from platvib.model import platform as plat

        iso = spec.isolator
        self.idx = {nm: names.index(nm) for nm in ("z_s", "pitch_s", "roll_s")}
        self.idx.update({nm: names.index(nm) for nm in ("z_u", "pitch_u", "roll_u")})
        g = np.asarray(gravity, dtype=float) if spec.gravity > 0 else np.zeros(len(names))
        self.points, self.k = plat.mount_table(iso)
        self.load = plat.mount_loads(iso, g[[self.idx[n] for n in ("z_s", "pitch_s", "roll_s")]])
        self.tyre = bool(iso.has_tyre)
        if self.tyre:
            self.wheels = plat.tyre_points(spec)
            self.k_t = np.full(len(self.wheels), iso.tyre_stiffness / len(self.wheels))
            self.tyre_load = plat.tyre_loads(
                spec, g[[self.idx[n] for n in ("z_u", "pitch_u", "roll_u")]]
            )
        self.nv = len(names)

    @staticmethod
    def _rows(pitch: float, roll: float):
        """Third row of ``Ry(pitch) Rx(roll)`` and its derivatives in pitch and roll."""
        cp, sp, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
        e = np.array([-sp, cp * sr, cp * cr])
        e_p = np.array([-cp, -sp * sr, -sp * cr])
        e_r = np.array([0.0, cp * cr, -cp * sr])
        return e, e_p, e_r

    @staticmethod
    def _rot(pitch: float, roll: float):
        """``Ry(pitch) Rx(roll)`` and its derivatives in pitch and roll."""
        cp, sp, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
        ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        ry_p = np.array([[-sp, 0.0, cp], [0.0, 0.0, 0.0], [-cp, 0.0, -sp]])
        rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
        rx_r = np.array([[0.0, 0.0, 0.0], [0.0, -sr, -cr], [0.0, cr, -sr]])
        return ry @ rx, ry_p @ rx, ry @ rx_r

    def deflections(self, q: np.ndarray, ground: float):
        """Length changes ``d`` of mounts and tyres and their gradients over all DOFs."""
        ix = self.idx
        e, e_p, e_r = self._rows(q[ix["pitch_u"]], q[ix["roll_u"]])
        r_s, r_sp, r_sr = self._rot(q[ix["pitch_s"]], q[ix["roll_s"]])
        pts = self.points
        v = pts @ (r_s - np.eye(3)).T
        v[:, 2] += q[ix["z_s"]]
        d = v @ e
        grad = np.zeros((len(pts), self.nv))
        grad[:, ix["z_s"]] = e[2]
        grad[:, ix["pitch_s"]] = pts @ r_sp.T @ e
        grad[:, ix["roll_s"]] = pts @ r_sr.T @ e
        grad[:, ix["pitch_u"]] = v @ e_p
        grad[:, ix["roll_u"]] = v @ e_r
        if not self.tyre:
            return d, grad, None, None
        w = self.wheels
        d_t = q[ix["z_u"]] + w @ e - w[:, 2] - ground
        grad_t = np.zeros((len(w), self.nv))
        grad_t[:, ix["z_u"]] = 1.0
        grad_t[:, ix["pitch_u"]] = w @ e_p
        grad_t[:, ix["roll_u"]] = w @ e_r
        return d, grad, d_t, grad_t

    def force(self, q: np.ndarray, ground: float = 0.0) -> np.ndarray:
        """Generalised spring forces ``-dV/dq`` over all DOFs [N, N m]."""
        d, grad, d_t, grad_t = self.deflections(q, ground)
        f = (self.load - self.k * d) @ grad
        if self.tyre:
            f += (self.tyre_load - self.k_t * d_t) @ grad_t
        return f

    def potential(self, q: np.ndarray, ground: float = 0.0) -> float:
        """Spring energy ``sum k (d - F/k)^2 / 2`` [J]."""
        d, _, d_t, _ = self.deflections(q, ground)
        v = 0.5 * np.sum(self.k * (d - self.load / self.k) ** 2)
        if self.tyre:
            v += 0.5 * np.sum(self.k_t * (d_t - self.tyre_load / self.k_t) ** 2)
        return float(v)


@dataclass(frozen=True, eq=False)
class Simulation:
    """A simulated time history.

    Attributes:
        time_s: Sample times [s].
        state: States ``(q_f - q0_f, q_f')`` per sample, shape ``(len(t), 2n)``.
        input: ``(x, x', x'')`` of the input per sample [m, m/s, m/s^2].
        outputs: Output name -> displacement from equilibrium per sample [m or rad].
        linear: True for the linear model, False for the nonlinear dynamics.
    """

    time_s: np.ndarray
    state: np.ndarray
    input: np.ndarray
    outputs: dict[str, np.ndarray]
    linear: bool


class Simulator:
    """Nonlinear (Pinocchio) and linear time integration of a model about its configuration.

    Args:
        lin: The linear model at the configuration (from :func:`platvib.analysis.linear.linearize`);
            its spec (variant, gravity), configuration, springs and dampers are simulated.

    Attributes:
        A: First-order matrix of the linearisation in ``z = (q_f - q0_f, q_f')``.
        B: Input matrix for ``u = (x, x', x'')``.
    """

    def __init__(self, lin: LinearModel):
        import pinocchio as pin

        from platvib.model.multibody import build

        self._pin = pin
        self.lin = lin
        rb = build(lin.spec)
        self.model = rb.model
        self.data = rb.model.createData()
        self.tool_frame = rb.tool_frame
        self.q0 = rb.q_full([lin.q[name] for name in lin.spec.joint_names])
        names = lin.dof_names
        self.free = np.array([names.index(n) for n in lin.free_names], dtype=int)
        # prescribed chain DOFs and their motion per unit input: the input DOF itself, or
        # (rocking platform) the body's heave/pitch/roll following all wheels together
        rocking = tuple(getattr(lin, "prescribed_names", ()) or ())
        if rocking and getattr(lin, "P", None) is not None:
            self.prescribed = np.array([names.index(nm) for nm in rocking], dtype=int)
            self.input_shape = np.asarray(lin.P, dtype=float).sum(axis=1)
        elif lin.input_name in names:
            self.prescribed = np.array([names.index(lin.input_name)], dtype=int)
            self.input_shape = np.ones(1)
        else:  # tyre: the ground is not a chain DOF
            self.prescribed = None
            self.input_shape = np.zeros(0)
        n = lin.n
        self.n = n
        minv = np.linalg.inv(lin.M)
        a = first_order(lin.M, lin.C, lin.K)
        b = np.zeros((2 * n, 3))
        b[n:, 0] = minv @ lin.b_k
        b[n:, 1] = minv @ lin.b_c
        b[n:, 2] = minv @ lin.b_m
        self.A, self.B = a, b
        self.K_spring = np.array(lin.K_spring, dtype=float)
        self.C = np.array(lin.C, dtype=float)
        # spring/damper input terms: b_k without its gravity part -dg/dq[f, b] (Pinocchio
        # computes gravity itself), b_c as it is (zero unless a damper spans the input)
        self.bk_spring, self.bc_spring = np.array(lin.b_k, dtype=float), np.array(lin.b_c)
        if self.prescribed is not None and lin.spec.gravity > 0:
            dg = rb.gravity_derivative(self.q0)
            self.bk_spring += dg[np.ix_(self.free, self.prescribed)] @ self.input_shape
        # servo (and spring) preload: q0 is the loaded equilibrium
        self.tau0 = np.array(lin.gravity_load, dtype=float) if lin.spec.gravity > 0 else np.zeros(n)
        #: Rocking platform on an isolator: mounts (and tyres) as nonlinear springs, or None.
        self.springs = None
        if lin.spec.platform.rocking and lin.spec.isolator is not None:
            self._rocking_springs(lin, rb)
        pin.framesForwardKinematics(self.model, self.data, self.q0)
        self.tool0 = np.array(self.data.oMf[self.tool_frame].translation)
        self.potential0 = float(pin.computePotentialEnergy(self.model, self.data, self.q0))
        eig = np.linalg.eigvals(a)
        #: Slowest modal decay rate min(-Re lambda) [1/s].
        self.slowest_decay = float(np.min(-eig.real))
        from scipy.linalg.lapack import dposv

        self._posv = dposv
        self._kc = np.hstack([self.K_spring, self.C])
        f0, f1 = int(self.free[0]), int(self.free[-1]) + 1
        contiguous = np.array_equal(self.free, np.arange(f0, f1))
        self._fidx = slice(f0, f1) if contiguous else self.free  # fast indexing
        self._ixff = (self._fidx, self._fidx) if contiguous else np.ix_(self.free, self.free)
        self._v = np.zeros(self.model.nv)
        self._q = self.q0.copy()
        self._a = np.zeros(self.model.nv)

    def _rocking_springs(self, lin: LinearModel, rb) -> None:
        """Mounts and tyres as nonlinear springs at their points (:class:`_MountSprings`).

        Their linear blocks leave ``K_spring`` (joint springs stay linear, dampers stay
        ``C``); they carry their share of the preload ``tau0`` and the ground input.
        """
        from platvib.model import platform as plat

        names = lin.dof_names
        g_full = rb.gravity(self.q0) if lin.spec.gravity > 0 else np.zeros(len(names))
        springs = _MountSprings(lin.spec, names, g_full)
        blocks = np.zeros((len(names), len(names)))
        sprung = [springs.idx[nm] for nm in ("z_s", "pitch_s", "roll_s")]
        blocks[np.ix_(sprung, sprung)] = plat.mount_matrices(lin.spec.isolator, 1.0)[0]
        if springs.tyre:
            unsprung = [springs.idx[nm] for nm in ("z_u", "pitch_u", "roll_u")]
            blocks[np.ix_(unsprung, unsprung)] += plat.tyre_matrices(lin.spec)[0]
        ff = np.ix_(self.free, self.free)
        self.K_spring = self.K_spring - blocks[ff]
        # the ground (tyres) and the prescribed body (mounts) act through the springs now:
        # no joint spring spans the input, so the linear spring input vanishes
        self.bk_spring = np.zeros(self.n)
        self.tau0 = np.asarray(g_full[self.free] - springs.force(self.q0)[self.free])
        self.springs = springs
        self._potential_springs0 = springs.potential(self.q0)

    # ---------------------------------------------------------------- dynamics
    def _full(self, z: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.n
        q, v = self._q, self._v
        q[:] = self.q0
        q[self._fidx] += z[:n]
        v[self._fidx] = z[n:]
        if self.prescribed is not None:
            q[self.prescribed] += self.input_shape * u[0]
            v[self.prescribed] = self.input_shape * u[1]
        return q, v

    def acceleration(
        self, z: np.ndarray, u: np.ndarray, force: np.ndarray | None = None
    ) -> np.ndarray:
        """Free-DOF accelerations of the nonlinear dynamics [m/s^2, rad/s^2].

        Args:
            z: State ``(q_f - q0_f, q_f')``.
            u: Input ``(x, x', x'')`` [m, m/s, m/s^2].
            force: Extra generalised force on the free DOFs [N, N m] (an actuator), or None.
        """
        pin = self._pin
        q, v = self._full(z, u)
        acc = self._a
        if self.prescribed is not None:
            acc[self.prescribed] = self.input_shape * u[2]
        h = pin.rnea(self.model, self.data, q, v, acc)  # h(q, v) + M[:, b] x''
        mff = pin.crba(self.model, self.data, q)[self._ixff]  # upper triangle filled
        rhs = (
            self.tau0 - self._kc @ z + self.bk_spring * u[0] + self.bc_spring * u[1] - h[self._fidx]
        )
        if self.springs is not None:
            rhs = rhs + self.springs.force(q, u[0])[self._fidx]
        if force is not None:
            rhs = rhs + force
        _, qdd, info = self._posv(mff, rhs, lower=0)  # Cholesky on the upper triangle
        if info != 0:
            raise UnstableError(
                f"mass matrix not positive definite (LAPACK info {info})", field="model"
            )
        return qdd

    def energy(self, z: np.ndarray) -> float:
        """Mechanical energy relative to the equilibrium, input at rest [J].

        ``T(q, q') + V_gravity(q) - V_gravity(q0) + dq^T K_s dq / 2 - tau0^T dq``: conserved
        by the undamped, unforced dynamics (the preload is a constant force).

        Args:
            z: State ``(q_f - q0_f, q_f')`` (input at rest).
        """
        pin = self._pin
        n = self.n
        q, v = self._full(z, np.zeros(3))
        kinetic = float(pin.computeKineticEnergy(self.model, self.data, q, v))
        grav = float(pin.computePotentialEnergy(self.model, self.data, q)) - self.potential0
        dq = z[:n]
        if self.springs is not None:
            grav += self.springs.potential(q) - self._potential_springs0
        return kinetic + grav + 0.5 * dq @ self.K_spring @ dq - self.tau0 @ dq

    def tool_displacement(self, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Tool-point displacement from equilibrium in the ground frame [m].

        Args:
            z: State ``(q_f - q0_f, q_f')``.
            u: Input ``(x, x', x'')`` [m, m/s, m/s^2].
        """
        pin = self._pin
        q, _ = self._full(z, u)
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(self.data.oMf[self.tool_frame].translation) - self.tool0

    # ---------------------------------------------------------------- integration
    def max_steps(self, outputs: int = 1) -> int:
        """Most steps one :meth:`run` may take: its arrays stay under :data:`MAX_RUN_BYTES`.

        Args:
            outputs: Number of recorded outputs.
        """
        return int(MAX_RUN_BYTES // bytes_per_step(self.n, outputs))

    def run(
        self,
        excitation: Callable[[np.ndarray], np.ndarray] | None,
        duration_s: float,
        step_s: float,
        *,
        outputs: Sequence[str] = ("ee_z",),
        linear: bool = False,
        order: int = 4,
        z0: np.ndarray | None = None,
        record_from: int = 0,
    ) -> Simulation:
        """Integrate from ``z0`` (default: rest at equilibrium) for ``duration_s``.

        Args:
            excitation: Input ``t -> (x, x', x'')`` (a :class:`Sine`, :class:`Chirp`,
                :class:`Profile` ...), or None for free vibration.
            duration_s: Simulated time [s].
            step_s: Fixed step [s].
            outputs: Output names (DOFs, the input, ``ee_x``/``ee_y``/``ee_z``).
            linear: Integrate the linear model (exact discretisation) instead.
            order: Order of the exponential Adams-Bashforth scheme for the remainder (1-4).
            z0: Initial state ``(q_f - q0_f, q_f')``.
            record_from: First step whose outputs are computed (earlier samples are NaN).

        Returns:
            The time history.

        Raises:
            UnstableError: the integration blew up (step too large for the amplitude).
        """
        if not (math.isfinite(step_s) and step_s > 0):
            raise ArgumentError(f"step must be > 0, got {step_s}", field="step_s")
        if order not in (1, 2, 3, 4):
            raise ArgumentError(f"order must be 1-4, got {order}", field="order")
        check_positive("duration_s", duration_s)
        names = tuple(outputs)
        steps = int(round(duration_s / step_s))
        cap = self.max_steps(len(names))
        if steps < 1 or steps > cap:
            raise ArgumentError(
                f"need 1 to {cap:.3g} steps (about {MAX_RUN_BYTES / 1e9:g} GB of arrays), "
                f"got {steps} ({duration_s:g} s at {step_s:g} s)",
                field="duration_s",
            )
        rows, direct = self.lin.output_map(names)  # validates the names
        n2 = 2 * self.n
        h = step_s
        phis = phi_functions(self.A, h, max(order, len(INPUT_NODES)))
        phi0 = phis[0]
        w_in = [w @ self.B for w in weights(phis, h, INPUT_NODES)]
        t_fine = np.arange(3 * steps + 1) * (h / 3.0)
        if excitation is None:
            u_fine = np.zeros((t_fine.size, 3))
        else:
            u_fine = np.asarray(excitation(t_fine), dtype=float)
        # forced part of each step, exact for a cubic input over the step
        forced = sum(u_fine[i : 3 * steps : 3][:, :] @ w_in[i].T for i in range(3))
        forced = forced + u_fine[3 : 3 * steps + 1 : 3] @ w_in[3].T
        z = np.zeros((steps + 1, n2))
        if z0 is not None:
            z[0] = np.asarray(z0, dtype=float)
        u_k = u_fine[::3]
        if linear:
            for k in range(steps):
                z[k + 1] = phi0 @ z[k] + forced[k]
        else:
            self._integrate(z, u_k, forced, phis, h, order)
        if not np.isfinite(z).all() or np.abs(z).max() > 1e3:
            raise UnstableError(
                f"the simulation diverged (step {h:.3g} s, order {order}): "
                "use a smaller step or amplitude",
                field="step_s",
            )
        t = np.arange(steps + 1) * h
        out = self._outputs(names, rows, direct, z, u_k, linear, record_from)
        return Simulation(time_s=t, state=z, input=u_k, outputs=out, linear=linear)

    def _outputs(self, names, rows, direct, z, u_k, linear: bool, record_from: int) -> dict:
        """Output histories: tool points by forward kinematics (nonlinear runs), else linear."""
        n = self.n
        steps = z.shape[0] - 1
        tool = None
        if any(nm in TOOL_OUTPUTS for nm in names) and not linear:
            tool = np.full((steps + 1, 3), np.nan)
            for k in range(record_from, steps + 1):
                tool[k] = self.tool_displacement(z[k], u_k[k])
        out: dict[str, np.ndarray] = {}
        for i, name in enumerate(names):
            if name in TOOL_OUTPUTS and not linear:
                out[name] = tool[:, TOOL_OUTPUTS.index(name)]
            else:
                out[name] = z[:, :n] @ rows[i] + direct[i] * u_k[:, 0]
        return out

    def _integrate(self, z, u_k, forced, phis, h, order) -> None:
        """ETD-AB recursion ``z+ = e^{hA} z + forced + sum_i W_i R_(k-i)`` (R: remainder)."""
        n = self.n
        n2 = 2 * n
        w_r = weights(phis, h, [-float(i) for i in range(order)])
        # one matrix for [z_k, R_k, R_(k-1), ...]; R lives in the velocity rows only
        big = np.hstack([phis[0]] + [w[:, n:] for w in w_r])
        hist = np.zeros(n2 + order * n)
        a_low = self.A[n:]
        b_low = self.B[n:]
        acc = self.acceleration
        steps = forced.shape[0]
        # before t=0 the system rests at equilibrium: the remainder history is the
        # remainder at the initial state (zero at rest)
        r0 = acc(z[0], u_k[0]) - a_low @ z[0] - b_low @ u_k[0]
        for i in range(order):
            hist[n2 + i * n : n2 + (i + 1) * n] = r0
        for k in range(steps):
            hist[:n2] = z[k]
            if k:
                hist[n2 + n :] = hist[n2:-n].copy()
                hist[n2 : n2 + n] = acc(z[k], u_k[k]) - a_low @ z[k] - b_low @ u_k[k]
            z[k + 1] = big @ hist + forced[k]
            if k % 4096 == 0 and not np.isfinite(z[k + 1]).all():
                z[k + 1 :] = np.nan  # diverged: the caller raises
                return

    def free_vibration(
        self, z0: np.ndarray, duration_s: float, step_s: float, *, order: int = 4
    ) -> Simulation:
        """Free vibration (no input) from the initial state ``z0``.

        Args:
            z0: Initial state ``(q_f - q0_f, q_f')``.
            duration_s: Simulated time [s].
            step_s: Fixed step [s].
            order: Order of the exponential Adams-Bashforth scheme (1-4).
        """
        return self.run(None, duration_s, step_s, outputs=(), order=order, z0=z0)
