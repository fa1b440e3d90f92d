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

Integrator (``method="etd"``, the default): the state is split as ``z' = L z + [0; N(t, z)]``
with ``L`` the first-order matrix of ``M_ff(q_r)``, ``C`` and ``K_s + dg/dq(q_r)`` at the
reference (re-linearised when ``M_ff`` along the reference has drifted by
:data:`MASS_DRIFT`: only while the arm moves) and ``N`` everything else, evaluated exactly
(one RNEA, one CRBA and one Cholesky solve per evaluation). The linear part, every mode up to
the ~1.2 kHz wrist included, is integrated exactly by the exponential Runge-Kutta scheme of
:class:`~platvib.apps.simulate.integrator.ExponentialRK4` (its phi functions from one
eigen-decomposition of ``L``), so no mode limits the step: steps of at most ``max_step_s``
(2 ms) land on every knot of the profile and of the arm's motion, each checked by the
embedded third-order estimate (halved where it exceeds the tolerance), and the outputs
between them come from the scheme's dense output. The same physics by
``scipy.integrate.solve_ivp`` (``method="BDF"``, ``"Radau"``, ``"DOP853"`` ...: the previous
path, kept as the reference and the benchmark's baseline) takes ~10 kHz steps and two orders
of magnitude longer. Output: the tool's deviation from its rest position in the platform's
frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from platvib.analysis.linear import LinearModel
from platvib.analysis.platform_input import axis_index
from platvib.errors import ArgumentError, UnstableError

__all__ = ["DriveSimulation", "simulate_drive"]


@dataclass(frozen=True)
class DriveSimulation:
    """A nonlinear drive simulation.

    Attributes:
        time_s: Sample times [s].
        tool_deviation: Tool deviation in the platform frame (3 x len(time_s)) [m].
        free_deviation: Free-DOF deviations from the pose (n x len(time_s)) [m or rad].
        stats: The integrator's work: ``steps``, ``halvings`` and ``linearisations``
            (``etd``), or ``evaluations`` of the right-hand side (``solve_ivp``).
    """

    time_s: np.ndarray
    tool_deviation: np.ndarray
    free_deviation: np.ndarray
    stats: dict = field(default_factory=dict)


def _kinematics_at(profile, v: np.ndarray, x: np.ndarray, t: np.ndarray, side: str):
    """Position, velocity and acceleration of a piecewise-linear acceleration profile at the
    times ``t`` (``v``, ``x``: :meth:`Profile.integrals`); at a step of the acceleration its
    value after the step (``side="right"``) or before it (``"left"``: the end of an
    integration step that lands on it)."""
    times, acc = profile.time_s, profile.acceleration
    k = np.clip(np.searchsorted(times, t, side=side) - 1, 0, times.size - 2)
    h = times[k + 1] - times[k]
    slope = np.where(h > 0, (acc[k + 1] - acc[k]) / np.where(h > 0, h, 1.0), 0.0)
    tau = t - times[k]
    pos = x[k] + v[k] * tau + acc[k] * tau**2 / 2 + slope * tau**3 / 6
    vel = v[k] + acc[k] * tau + slope * tau**2 / 2
    a = acc[k] + slope * tau
    after = t >= times[-1] if side == "right" else t > times[-1]
    pos = np.where(after, x[-1] + v[-1] * (t - times[-1]), pos)
    return pos, np.where(after, v[-1], vel), np.where(after, 0.0, a)


class _Drive:
    """The planar-base model of a linear model's spec, its pose, preload and springs, and the
    free DOFs' equations of motion under a prescribed drive."""

    def __init__(self, lin: LinearModel, axis: str, profile, trajectory=None) -> None:
        import pinocchio as pin

        from platvib.analysis.platform_input import _planar

        self.pin = pin
        self.lin = lin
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
        pos, vel, acc = (
            float(x[0])
            for x in _kinematics_at(
                self.profile, self.v_knots, self.x_knots, np.array([t]), "right"
            )
        )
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


class _Rows:
    """The known part of the configuration at a set of times, one row each: the planar base
    at its world pose, the joints on the reference, velocities (base in its own axes),
    the known accelerations (base and reference), the preload, the platform's pose."""

    def __init__(self, drive: _Drive, t: np.ndarray, side: str, preload: bool = True) -> None:
        pin, model, data = drive.pin, drive.model, drive.data
        count = t.size
        pos, vel, acc = _kinematics_at(drive.profile, drive.v_knots, drive.x_knots, t, side)
        xw, vw, aw = (np.zeros((count, 3)) for _ in range(3))
        xw[:, drive.col], vw[:, drive.col], aw[:, drive.col] = pos, vel, acc
        c, s = np.cos(xw[:, 2]), np.sin(xw[:, 2])
        rt = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], 1)  # R^T per row
        v_loc = np.einsum("kij,kj->ki", rt, vw[:, :2])
        jv = np.stack([-v_loc[:, 1], v_loc[:, 0]], -1)
        a_loc = np.einsum("kij,kj->ki", rt, aw[:, :2]) - vw[:, 2:3] * jv
        self.q = np.tile(drive.q0, (count, 1))
        self.v = np.zeros((count, model.nv))
        self.a = np.zeros((count, model.nv))
        self.tau = np.tile(drive.g0, (count, 1))
        if drive.trajectory is not None:
            q_r, v_r, a_r = drive.trajectory(t)
            self.q[:, drive.arm_v + 1], self.v[:, drive.arm_v], self.a[:, drive.arm_v] = (
                q_r,
                v_r,
                a_r,
            )
            for i in range(count if preload else 0):  # the feedforward, base at rest
                tau = pin.rnea(model, data, self.q[i], self.v[i], self.a[i])
                self.tau[i, drive.arm_z] = tau[drive.arm_v]
        self.q_ref = self.q.copy()  # the reference: base at the origin
        self.q[:, 0], self.q[:, 1], self.q[:, 2], self.q[:, 3] = xw[:, 0], xw[:, 1], c, s
        self.v[:, :2], self.v[:, 2] = v_loc, vw[:, 2]
        self.a[:, :2], self.a[:, 2] = a_loc, aw[:, 2]
        self.xw, self.rt = xw, rt


class _Fast:
    """The free DOFs' deviation acceleration of :meth:`_Drive.rhs` evaluated with few
    allocations (one RNEA, one CRBA, one Cholesky solve), and the linear part: the
    first-order matrix of ``M(q_r)``, ``C`` and ``K_s + dg/dq(q_r)`` at the reference."""

    def __init__(self, drive: _Drive) -> None:
        from scipy.linalg.lapack import dposv

        self.d = drive
        self.posv = dposv
        n = drive.n
        f0 = int(drive.free[0])
        contiguous = np.array_equal(drive.free, np.arange(f0, f0 + n))
        self.vf = slice(f0, f0 + n) if contiguous else drive.free
        self.qf = slice(f0 + 1, f0 + 1 + n) if contiguous else drive.free + 1
        self.ff = (self.vf, self.vf) if contiguous else drive.ff
        self.kc = np.hstack([drive.k_s, drive.c_f])
        self.n, self.model, self.data = n, drive.model, drive.data
        self.rnea, self.crba = drive.pin.rnea, drive.pin.crba
        self._qz = np.zeros(n)
        self._q = np.zeros(drive.model.nq)
        self._v = np.zeros(drive.model.nv)
        self.jv = np.zeros((n, 2 * n))  # velocity rows of the linear part
        self.m_lin = None
        self.updates = 0

    def acceleration(self, q_t, v_t, a_t, tau_t, z: np.ndarray) -> np.ndarray:
        """Deviation acceleration at the known row ``(q_t, v_t, a_t, tau_t)`` and state z."""
        q, v, n = self._q, self._v, self.n
        np.add(q_t[self.qf], z[:n], out=self._qz)
        q[:] = q_t
        q[self.qf] = self._qz
        v[:] = v_t
        v[self.vf] += z[n:]
        bias = self.rnea(self.model, self.data, q, v, a_t)
        m = self.crba(self.model, self.data, q)[self.ff]
        _, acc, info = self.posv(m, tau_t - self.kc @ z - bias[self.vf], lower=0)
        if info != 0:
            raise UnstableError(
                f"mass matrix not positive definite (LAPACK info {info})", field="model"
            )
        return acc

    def linear_part(self, q_ref: np.ndarray) -> np.ndarray:
        """The first-order matrix at the reference configuration ``q_ref`` (base at rest)."""
        from platvib.analysis.statespace import first_order

        d = self.d
        m = np.array(d.pin.crba(d.model, d.data, q_ref)[self.ff])
        m = np.triu(m) + np.triu(m, 1).T
        dg = d.pin.computeGeneralizedGravityDerivatives(d.model, d.data, q_ref)[self.ff]
        self.m_lin = m
        diag = np.sqrt(np.diag(m))
        self.m_scale = 1.0 / np.outer(diag, diag)
        self.updates += 1
        a = first_order(m, d.c_f, d.k_s + dg)
        self.jv[:] = a[d.n :]
        return a

    def mass_drift(self, q_ref: np.ndarray) -> float:
        """Largest change of ``M_ff`` at ``q_ref`` from the linear part's, each entry relative
        to ``sqrt(M_ii M_jj)`` (the scale of its DOFs' inertias)."""
        d = self.d
        m = d.pin.crba(d.model, d.data, q_ref)[self.ff]
        return float(np.abs(np.triu(m - self.m_lin) * self.m_scale).max())


#: Drift of the mass matrix along the reference (:meth:`_Fast.mass_drift`) after which the
#: exact linear part is re-linearised (the drift enters the remainder, integrated explicitly;
#: 2e-2 kept the tool deviation within 1e-6 of its peak of DOP853 at rtol 1e-9 on the
#: ``paper`` model's paths, 5e-3 the same at twice the linearisations).
MASS_DRIFT = 2e-2

#: Halvings of a step the error estimate may ask before the run is refused.
MAX_HALVINGS = 10


def _plan(knots: np.ndarray, max_step_s: float) -> np.ndarray:
    """Step boundaries: every knot (those within 1e-9 s of the previous merged into it), each
    interval between them cut into equal steps of at most ``max_step_s``."""
    keep = np.concatenate([[True], np.diff(knots) > 1e-9])
    keep[-1] = True
    knots = np.concatenate([knots[:-1][keep[:-1]], knots[-1:]])
    if knots.size > 1 and knots[-1] - knots[-2] <= 1e-9:
        knots = np.delete(knots, -2)
    gaps = np.diff(knots)
    parts = np.maximum(1, np.ceil(gaps / max_step_s - 1e-9)).astype(int)
    pieces = [knots[:1]]
    for t0, gap, m in zip(knots[:-1], gaps, parts):
        pieces.append(t0 + gap * np.arange(1, m + 1) / m)
    out = np.concatenate(pieces)
    out[np.cumsum(np.concatenate([[0], parts]))] = knots  # the knots exactly
    return out


#: Simulated time between two checks of the mass matrix's drift along the reference [s].
DRIFT_CHECK_S = 5e-3


def _integrate_etd(drive: _Drive, times_s, knots, max_step_s, rtol, atol):
    """The state at ``times_s`` by :class:`~platvib.apps.simulate.integrator.ExponentialRK4`
    on the linearisation along the reference (re-linearised when the mass matrix has drifted
    by :data:`MASS_DRIFT`), each step's error estimate held to the tolerance of
    :class:`_Check` by halving the step; the outputs between steps by the scheme's dense
    output. Returns the states and the work done."""
    from platvib.apps.simulate.integrator import ExponentialRK4

    n = drive.n
    fast = _Fast(drive)
    rk = ExponentialRK4(n)
    bounds = _plan(knots, max_step_s)
    mids = 0.5 * (bounds[:-1] + bounds[1:])
    start = _Blocks(drive, bounds[:-1], "right")
    middle = _Blocks(drive, mids, "right")
    end = _Blocks(drive, bounds[1:], "left")
    arm = drive.trajectory
    window = (-1.0, -2.0) if arm is None else (arm.start_s, arm.start_s + arm.duration_s)
    rk.set_linear(fast.linear_part(middle.q_ref(0)))
    acc, jv = fast.acceleration, fast.jv

    def rows_at(t: np.ndarray):
        r = _Rows(drive, t, "right")
        return [(r.q[i], r.v[i], r.a[i], r.tau[i]) for i in range(t.size)]

    def remainder(row):
        return lambda _t, z: acc(*row, z) - jv @ z

    def row(rows: _Blocks, k: int):
        return rows.row(k)

    z = np.zeros(2 * n)
    # the error's norm: energy-like weights (sqrt of the stiffness and mass diagonals)
    weight = np.concatenate(
        [np.sqrt(np.abs(np.diag(drive.lin.K))), np.sqrt(np.abs(np.diag(drive.lin.M)))]
    )
    check = _Check(np.maximum(weight, 1e-12 * weight.max()), rtol, atol)
    out = np.zeros((2 * n, times_s.size))
    first = np.searchsorted(times_s, bounds, side="left")  # outputs from bounds[k] on
    n0 = acc(*row(start, 0), z) - jv @ z
    checked = -np.inf
    for k in range(bounds.size - 1):
        t0, h = bounds[k], bounds[k + 1] - bounds[k]
        if window[0] - h <= mids[k] <= window[1] + h and t0 - checked >= DRIFT_CHECK_S:
            checked = t0
            if fast.mass_drift(middle.q_ref(k)) > MASS_DRIFT:
                rk.set_linear(fast.linear_part(middle.q_ref(k)))
                n0 = acc(*row(start, k), z) - jv @ z
        check.accepted.clear()
        z0 = z
        z, n1 = _step(rk, z, t0, h, n0, row(middle, k), row(end, k), remainder, rows_at, check)
        for i in range(first[k], first[k + 1]):  # outputs in [t0, t0 + h)
            out[:, i] = z0 if times_s[i] == t0 else _dense(rk, check.accepted, times_s[i])
        n0 = n1
        if k + 1 < bounds.size - 1 and not np.array_equal(end.row(k)[2], start.row(k + 1)[2]):
            n0 = acc(*row(start, k + 1), z) - jv @ z  # a step of the acceleration: right limit
    out[:, first[-1] :] = z[:, None]  # the last bound (the last output time)
    stats = {"steps": bounds.size - 1, "halvings": check.halvings,
             "linearisations": fast.updates}  # fmt: skip
    return out, stats


class _Blocks:
    """:class:`_Rows` of many times built a block at a time (memory bounded on long runs),
    read in ascending order."""

    SIZE = 4096

    def __init__(self, drive: _Drive, t: np.ndarray, side: str) -> None:
        self.drive, self.t, self.side = drive, t, side
        self._blocks: dict[int, _Rows] = {}

    def _block(self, k: int) -> tuple[_Rows, int]:
        b, i = divmod(k, self.SIZE)
        rows = self._blocks.get(b)
        if rows is None:
            self._blocks = {key: v for key, v in self._blocks.items() if key == b - 1}
            rows = _Rows(self.drive, self.t[b * self.SIZE : (b + 1) * self.SIZE], self.side)
            self._blocks[b] = rows
        return rows, i

    def row(self, k: int) -> tuple:
        """``(q, v, a, tau)`` of time ``k``."""
        rows, i = self._block(k)
        return rows.q[i], rows.v[i], rows.a[i], rows.tau[i]

    def q_ref(self, k: int) -> np.ndarray:
        """The reference configuration (base at the origin) of time ``k``."""
        rows, i = self._block(k)
        return rows.q_ref[i]


def _dense(rk, accepted, t: float) -> np.ndarray:
    """The dense output at ``t`` from the accepted (sub)step that holds it."""
    for t0, h, last in accepted:
        if t < t0 + h or last is accepted[-1][2]:  # the last part: its end may round below t
            rk.last = last
            return rk.dense(min((t - t0) / h, 1.0))
    raise RuntimeError(f"internal: no step holds the output time {t}")


class _Check:
    """The step's error test: ``|W err| <= atol |W| + rtol max_t |W z(t)|`` (2-norms, ``W`` the
    weights), the peak running over the accepted steps."""

    def __init__(self, weight: np.ndarray, rtol: float, atol: float) -> None:
        self.w, self.rtol = weight, rtol
        self.floor = atol * float(np.linalg.norm(weight))
        self.peak = 0.0
        self.halvings = 0
        self.accepted: list = []  # (t0, h, the scheme's last step) of this step's parts

    def accept(self, z1: np.ndarray, err: np.ndarray) -> bool:
        """Whether a step to ``z1`` with the error estimate ``err`` is within tolerance."""
        wz, we = self.w * z1, self.w * err
        size = math.sqrt(wz @ wz)
        ok = math.sqrt(we @ we) <= self.floor + self.rtol * max(self.peak, size)
        if ok:
            self.peak = max(self.peak, size)
        return ok


def _step(rk, z, t0, h, n0, mid, fin, remainder, rows_at, check: _Check, depth: int = 0):
    """One checked step: accepted if its error estimate is within the tolerance, else two
    half steps (recursively)."""
    rem_mid, rem_end = remainder(mid), remainder(fin)

    def piecewise(t, x):
        return rem_mid(t, x) if t < t0 + 0.75 * h else rem_end(t, x)

    z1, n1, err = rk.step(t0, z, h, n0, piecewise)
    if not np.isfinite(z1).all():
        raise UnstableError("the drive simulation diverged", field="profile")
    if check.accept(z1, err):
        check.accepted.append((t0, h, rk.last))
        return z1, n1
    if depth >= MAX_HALVINGS:
        raise UnstableError(
            f"the drive simulation's error estimate is not met after {depth} halvings of "
            f"the step at t = {t0:.6g} s",
            field="rtol",
        )
    check.halvings += 1
    half = 0.5 * h
    quarter, middle, three = rows_at(np.array([t0 + 0.25 * h, t0 + half, t0 + 0.75 * h]))
    z, n0 = _step(rk, z, t0, half, n0, quarter, middle, remainder, rows_at, check, depth + 1)
    # the second half starts from the first's end (no knot inside a step: continuous there)
    return _step(rk, z, t0 + half, half, n0, three, fin, remainder, rows_at, check, depth + 1)


def simulate_drive(
    lin: LinearModel,
    axis: str,
    profile,
    times_s: np.ndarray,
    *,
    rtol: float = 1e-6,
    atol: float = 1e-12,
    trajectory=None,
    method: str = "etd",
    max_step_s: float = 2e-3,
) -> DriveSimulation:
    """Simulate the nonlinear dynamics while the platform follows ``profile`` along ``axis``.

    Args:
        lin: The linear model at the pose (its springs, damping and pose).
        axis: ``x``, ``y`` or ``yaw``.
        profile: The platform's acceleration (:class:`~platvib.apps.move.profiles.Profile`).
        times_s: Output times [s], ascending from 0.
        rtol: Relative tolerance: of each step's error estimate against the running peak of
            each state entry (``etd``), or of ``solve_ivp``.
        atol: Absolute tolerance [m, rad; m/s, rad/s].
        trajectory: The arm's joint reference during the drive
            (:class:`~platvib.apps.simulate.moving.JointTrajectory`, starting at the pose of
            ``lin``), or None (the arm holds the pose). ``free_deviation`` is then the
            deviation from the reference, ``tool_deviation`` from the rest path.
        method: ``etd``: the exponential Runge-Kutta scheme on the linearisation along the
            reference (module :mod:`platvib.apps.simulate.integrator`; steps of at most
            ``max_step_s``, landing on every output time and knot); or a ``solve_ivp``
            method (``BDF``, ``Radau``, ``DOP853`` ...: the plain alternative, the linear
            model's first-order matrix as the implicit methods' Jacobian).
        max_step_s: Largest step of ``etd`` [s]: every mode is in the exact linear part, so
            the step follows the remainder and the input, not the stiffest mode.

    Raises:
        ArgumentError: a rocking platform (its mounts' geometry is not modelled here); a
            trajectory that does not fit the model or does not start at the pose.
        UnstableError: the integration diverged or its error estimate was not met.
    """
    if lin.spec.platform.rocking:
        raise ArgumentError(
            "the nonlinear drive simulation covers heave platforms only", field="simulate"
        )
    times_s = np.asarray(times_s, dtype=float)
    if not (math.isfinite(max_step_s) and max_step_s > 0):
        raise ArgumentError(f"must be > 0 [s], got {max_step_s!r}", field="max_step_s")
    drive = _Drive(lin, axis, profile, trajectory)
    n = drive.n
    arm = (
        []
        if trajectory is None
        else [trajectory.start_s, trajectory.start_s + trajectory.duration_s]
    )
    knots = np.unique(np.concatenate([profile.time_s, arm, [times_s[-1]]]))
    knots = knots[(knots >= 0.0) & (knots <= times_s[-1])]
    if method == "etd":
        out_z, stats = _integrate_etd(drive, times_s, knots, max_step_s, rtol, atol)
    else:
        out_z, stats = _integrate_ivp(drive, lin, times_s, knots, method, rtol, atol)
    tool_dev = _tool_deviation(drive, times_s, out_z)
    return DriveSimulation(
        time_s=times_s, tool_deviation=tool_dev, free_deviation=out_z[:n], stats=stats
    )


def _tool_deviation(drive: _Drive, times_s: np.ndarray, out_z: np.ndarray) -> np.ndarray:
    """The tool's deviation from its rest path at the output times (platform frame) [m]: the
    tool of the deflected configuration minus the reference's, both with the planar base at
    the origin (the base's rigid motion carries both alike, so their difference in the
    platform's axes is the same)."""
    pin, model, data, n, tool = drive.pin, drive.model, drive.data, drive.n, drive.tool
    out = np.zeros((times_s.size, 3))
    for lo in range(0, times_s.size, _Blocks.SIZE):  # a block at a time: memory bounded
        hi = min(lo + _Blocks.SIZE, times_s.size)
        ref = _Rows(drive, times_s[lo:hi], "right", preload=False).q_ref
        bent = ref.copy()
        bent[:, drive.free + 1] += out_z[:n, lo:hi].T
        for k in range(hi - lo):
            pin.forwardKinematics(model, data, bent[k])
            out[lo + k] = pin.updateFramePlacement(model, data, tool).translation
            pin.forwardKinematics(model, data, ref[k])
            out[lo + k] -= pin.updateFramePlacement(model, data, tool).translation
    return out.T


def _integrate_ivp(drive: _Drive, lin, times_s, knots, method, rtol, atol) -> np.ndarray:
    """The state at ``times_s`` by ``scipy.integrate.solve_ivp`` of :meth:`_Drive.rhs`,
    knot to knot (the input is smooth in each segment)."""
    from scipy.integrate import solve_ivp

    from platvib.analysis.statespace import first_order

    n = drive.n
    options = {"jac": first_order(lin.M, lin.C, lin.K)} if method in ("BDF", "Radau") else {}
    z = np.zeros(2 * n)
    out_z = np.zeros((2 * n, times_s.size))
    evaluations = 0
    for t0, t1 in zip(knots[:-1], knots[1:]):
        if t1 <= t0:
            continue
        sel = (times_s >= t0) & (times_s < t1)
        t_eval = np.append(times_s[sel], t1)
        sol = solve_ivp(
            drive.rhs, (t0, t1), z, method=method, rtol=rtol, atol=atol, t_eval=t_eval,
            **options,
        )  # fmt: skip
        if not sol.success:
            raise RuntimeError(f"internal: the drive simulation failed ({sol.message})")
        evaluations += sol.nfev
        out_z[:, sel] = sol.y[:, :-1]
        z = sol.y[:, -1]
        out_z[:, times_s == t1] = z[:, None]
    return out_z, {"evaluations": evaluations}
