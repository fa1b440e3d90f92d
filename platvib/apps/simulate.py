"""Time-domain truth: the nonlinear equations of motion and sinestream estimation.

The full model is integrated with Pinocchio's rigid-body dynamics::

    M(q) q'' + h(q, q') = tau0 - K_s (q - q0) - C q' + b_k x + b_c x'     (free DOFs)
    q_b = p x(t),  q_b' = p x'(t),  q_b'' = p x''(t)                      (prescribed DOFs)

where ``h = C(q, q') q' + g(q)`` comes from RNEA, ``K_s`` and ``C`` are the joint,
isolator (and tyre) springs and dampers of the linear model (the design's damping
rule at the analysed configuration), and ``tau0 = g(q0)`` is the constant servo (and
spring) preload that makes the analysed configuration ``q0`` the loaded equilibrium.
The prescribed DOF follows the input displacement, velocity and acceleration (``p = 1``;
on a rocking platform the body's heave, pitch and roll follow all wheels together,
``p = P 1``); under a tyre nothing is prescribed and the ground enters through the tyre
spring and damper. On a rocking platform with an isolator the mounts and tyres are
nonlinear vertical springs at their points, carrying their static loads (their forces
replace the mount and tyre blocks of ``K_s`` and their share of ``tau0``), so that the
linearisation has their preload stiffness too (:func:`platvib.model.platform.preload_stiffness`).

Integrator: an exponential integrator on the state ``z = (q_f - q0_f, q_f')``. The
linearisation ``z' = A z + B u`` at ``q0`` (the model of :mod:`platvib.analysis.linear`) is
integrated exactly by the matrix exponential, with the input ``u = (x, x', x'')``
interpolated by a cubic over each step (exact for a piecewise-cubic input); the small
nonlinear remainder ``R(z, t) = f(z, t) - A z - B u`` is carried by an exponential
Adams-Bashforth scheme (ETD-AB, order 1-4). The stiff wrist modes (up to ~1.2 kHz)
therefore impose no stability limit: the step is set by the input's period. With
``linear=True`` the remainder is dropped and the same recursion is the exact
discretisation of the linear model.

Sinestream estimation (like MATLAB's ``frestimate``): for each frequency a smooth
ramp over ``ramp_periods``, settling periods from the decay of the slowest mode
(``ln(1/settle_tolerance) / min(-Re lambda)``, not a constant), then
``estimation_periods`` whole periods over which the first harmonic (and the higher
ones) of input and outputs are taken by a DFT.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from platvib.analysis.linear import TOOL_OUTPUTS, LinearModel
from platvib.errors import ArgumentError, EstimationError, UnstableError

TWO_PI = 2.0 * math.pi

# --------------------------------------------------------------------------- inputs


def _smootherstep(t: np.ndarray, duration: float) -> tuple[np.ndarray, ...]:
    """Envelope 0 -> 1 over ``duration`` (C2: 10s^3 - 15s^4 + 6s^5) with two derivatives."""
    if duration <= 0:
        one = np.ones_like(t)
        return one, np.zeros_like(t), np.zeros_like(t)
    s = np.clip(t / duration, 0.0, 1.0)
    r = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
    inside = (t > 0) & (t < duration)
    r1 = np.where(inside, 30.0 * s * s * (1.0 - s) ** 2 / duration, 0.0)
    r2 = np.where(inside, 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / duration**2, 0.0)
    return r, r1, r2


def _modulate(env, carrier) -> np.ndarray:
    """``(x, x', x'')`` of the product of an envelope and a carrier, each ``(v, v', v'')``."""
    r, r1, r2 = env
    c, c1, c2 = carrier
    return np.stack([r * c, r1 * c + r * c1, r2 * c + 2.0 * r1 * c1 + r * c2], axis=-1)


@dataclass(frozen=True)
class Sine:
    """A sine input ``x = A r(t) sin(omega t)`` with a smooth (C2) ramp ``r`` from 0 to 1.

    Attributes:
        amplitude_m: Amplitude A [m].
        frequency_hz: Frequency [Hz].
        ramp_s: Ramp duration [s] (0: no ramp).
    """

    amplitude_m: float
    frequency_hz: float
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        _check_positive("frequency_hz", self.frequency_hz)
        _check_finite("amplitude_m", self.amplitude_m)
        if not self.ramp_s >= 0:
            raise ArgumentError(f"must be >= 0, got {self.ramp_s}", field="ramp_s")

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Displacement, velocity, acceleration at times ``t`` [s], shape ``t.shape + (3,)``."""
        t = np.asarray(t, dtype=float)
        w = TWO_PI * self.frequency_hz
        s, c = np.sin(w * t), np.cos(w * t)
        a = self.amplitude_m
        return _modulate(_smootherstep(t, self.ramp_s), (a * s, a * w * c, -a * w * w * s))


@dataclass(frozen=True)
class Chirp:
    """A linear chirp ``x = A r(t) sin(phi(t))`` sweeping ``f0 -> f1`` over ``duration_s``.

    Attributes:
        amplitude_m: Amplitude [m].
        f0_hz: Start frequency [Hz].
        f1_hz: End frequency [Hz] (held after ``duration_s``).
        duration_s: Sweep duration [s].
        ramp_s: Smooth ramp of the amplitude [s].
    """

    amplitude_m: float
    f0_hz: float
    f1_hz: float
    duration_s: float
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        _check_positive("f0_hz", self.f0_hz)
        _check_positive("f1_hz", self.f1_hz)
        _check_positive("duration_s", self.duration_s)
        _check_finite("amplitude_m", self.amplitude_m)

    def frequency_at(self, t: np.ndarray) -> np.ndarray:
        """Instantaneous frequency [Hz]."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration_s)
        return self.f0_hz + (self.f1_hz - self.f0_hz) * t / self.duration_s

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Displacement, velocity, acceleration at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        rate = (self.f1_hz - self.f0_hz) / self.duration_s
        tc = np.clip(t, 0.0, self.duration_s)
        phase = TWO_PI * (self.f0_hz * tc + 0.5 * rate * tc * tc)
        phase = phase + TWO_PI * self.f1_hz * (t - tc)
        w = TWO_PI * self.frequency_at(t)
        w1 = np.where((t > 0) & (t < self.duration_s), TWO_PI * rate, 0.0)
        a = self.amplitude_m
        s, c = np.sin(phase), np.cos(phase)
        return _modulate(
            _smootherstep(t, self.ramp_s), (a * s, a * w * c, a * (w1 * c - w * w * s))
        )


@dataclass(frozen=True, eq=False)
class Profile:
    """A sampled ground profile: displacement samples, interpolated by a C2 cubic spline.

    Attributes:
        time_s: Sample times [s], strictly increasing.
        displacement_m: Ground displacement at those times [m] (held before and after).
    """

    time_s: np.ndarray
    displacement_m: np.ndarray
    _spline: object = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from scipy.interpolate import CubicSpline

        t = np.asarray(self.time_s, dtype=float)
        x = np.asarray(self.displacement_m, dtype=float)
        if t.ndim != 1 or t.shape != x.shape or t.size < 4:
            raise ArgumentError(
                "time_s and displacement_m must be 1-D of the same length >= 4", field="profile"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x)) and np.all(np.diff(t) > 0)):
            raise ArgumentError(
                "times must be finite and strictly increasing, displacements finite",
                field="profile",
            )
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "displacement_m", x)
        object.__setattr__(self, "_spline", CubicSpline(t, x, bc_type="clamped"))

    @classmethod
    def from_road(cls, distance_m, height_m, speed_m_s: float) -> Profile:
        """A road height profile over distance [m] driven over at constant speed [m/s]."""
        _check_positive("speed_m_s", speed_m_s)
        return cls(np.asarray(distance_m, dtype=float) / speed_m_s, np.asarray(height_m))

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Displacement, velocity, acceleration at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, self.time_s[0], self.time_s[-1])
        inside = (t >= self.time_s[0]) & (t <= self.time_s[-1])
        sp = self._spline
        return np.stack(
            [sp(tc), np.where(inside, sp(tc, 1), 0.0), np.where(inside, sp(tc, 2), 0.0)], axis=-1
        )


def _check_positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ArgumentError(f"must be a finite number > 0, got {value!r}", field=name)


def _check_finite(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise ArgumentError(f"must be a finite number, got {value!r}", field=name)


# --------------------------------------------------------------------------- integrator


def phi_functions(a: np.ndarray, h: float, order: int) -> list[np.ndarray]:
    """``[phi_0(hA), ..., phi_order(hA)]`` by one matrix exponential of an augmented matrix.

    ``phi_0(Z) = e^Z``, ``phi_k(Z) = int_0^1 e^((1-s) Z) s^(k-1) / (k-1)! ds``.
    """
    from scipy.linalg import expm

    n = a.shape[0]
    big = np.zeros((n * (order + 1), n * (order + 1)))
    big[:n, :n] = h * a
    for k in range(order):
        big[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n] = np.eye(n)
    ex = expm(big)
    return [ex[:n, k * n : (k + 1) * n] for k in range(order + 1)]


def _weights(phis: list[np.ndarray], h: float, nodes: Sequence[float]) -> list[np.ndarray]:
    """Weights ``W_i`` with ``int_0^h e^(A(h-s)) p(s) ds = sum_i W_i p(nodes_i h)`` for the
    polynomial p through the nodes (in units of h): ``sum_j Vinv[j, i] h j! phi_{j+1}``."""
    nodes = np.asarray(nodes, dtype=float)
    vinv = np.linalg.inv(np.vander(nodes, increasing=True))
    ints = [h * math.factorial(j) * phis[j + 1] for j in range(nodes.size)]
    return [sum(vinv[j, i] * ints[j] for j in range(nodes.size)) for i in range(nodes.size)]


#: Memory budget of the arrays of one :meth:`Simulator.run` [bytes].
MAX_RUN_BYTES = 1.0e9

#: Most integration steps of one :func:`sinestream` over all its frequencies: ~6 min of
#: the nonlinear dynamics at the ~19 us per step of the default 100-point 1-100 Hz grid of
#: the built-in model (2.8e5 steps, 5 s).
MAX_SINESTREAM_STEPS = 20_000_000


def _bytes_per_step(n: int, outputs: int) -> int:
    """Upper estimate of the memory of one step of :meth:`Simulator.run` [bytes].

    Per step: the input on the fine grid (3 sub-steps, with the excitation's temporaries),
    the forced term and the state (``2n`` each, with a temporary), the outputs and the
    tool displacement. Measured peak (tracemalloc): 432 B for n = 7, estimate 656 B.
    """
    return 8 * (4 * 2 * n + 24 + outputs)


#: Input interpolation nodes over a step (units of the step): a cubic.
_INPUT_NODES = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)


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
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -minv @ lin.K
        a[n:, n:] = -minv @ lin.C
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

    def acceleration(self, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Free-DOF accelerations of the nonlinear dynamics [m/s^2, rad/s^2].

        Args:
            z: State ``(q_f - q0_f, q_f')``.
            u: Input ``(x, x', x'')`` [m, m/s, m/s^2].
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
        """Tool-point displacement from equilibrium in the ground frame [m]."""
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
        return int(MAX_RUN_BYTES // _bytes_per_step(self.n, outputs))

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
        _check_positive("duration_s", duration_s)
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
        phis = phi_functions(self.A, h, max(order, len(_INPUT_NODES)))
        phi0 = phis[0]
        w_in = [w @ self.B for w in _weights(phis, h, _INPUT_NODES)]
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
        out: dict[str, np.ndarray] = {}
        n = self.n
        tool_names = [nm for nm in names if nm in TOOL_OUTPUTS]
        tool = None
        if tool_names and not linear:
            tool = np.full((steps + 1, 3), np.nan)
            for k in range(record_from, steps + 1):
                tool[k] = self.tool_displacement(z[k], u_k[k])
        for i, name in enumerate(names):
            if name in TOOL_OUTPUTS and not linear:
                out[name] = tool[:, TOOL_OUTPUTS.index(name)]
            else:
                out[name] = z[:, :n] @ rows[i] + direct[i] * u_k[:, 0]
        return Simulation(time_s=t, state=z, input=u_k, outputs=out, linear=linear)

    def _integrate(self, z, u_k, forced, phis, h, order) -> None:
        """ETD-AB recursion ``z+ = e^{hA} z + forced + sum_i W_i R_(k-i)`` (R: remainder)."""
        n = self.n
        n2 = 2 * n
        w_r = _weights(phis, h, [-float(i) for i in range(order)])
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
        """Free vibration (no input) from the initial state ``z0``."""
        return self.run(None, duration_s, step_s, outputs=(), order=order, z0=z0)


# --------------------------------------------------------------------------- sinestream


@dataclass(frozen=True, eq=False)
class SinestreamResult:
    """Frequency response estimated from simulated sine responses.

    Attributes:
        frequency_hz: Frequencies [Hz].
        response: First-harmonic response over input, shape ``(outputs, frequencies)``.
        harmonics: ``|Y_k| / |Y_1|`` for k = 2..(1 + harmonics), shape
            ``(outputs, frequencies, harmonics)``: the nonlinear distortion.
        outputs: Output names.
        input_name: Input name.
        units: Units per output.
        amplitude_m: Input amplitude [m].
        settling_periods: Settling periods used per frequency.
        step_s: Integration step per frequency [s].
        linear: True when the linear model was simulated.
        seconds: Wall-clock time of the estimation [s].
    """

    frequency_hz: np.ndarray
    response: np.ndarray
    harmonics: np.ndarray
    outputs: tuple[str, ...]
    input_name: str
    units: tuple[str, ...]
    amplitude_m: float
    settling_periods: np.ndarray
    step_s: np.ndarray
    linear: bool
    seconds: float

    def to_frf(self):
        """The estimate as a :class:`platvib.analysis.frf.FrequencyResponse` (for plots and CSV)."""
        from platvib.analysis.frf import FrequencyResponse

        return FrequencyResponse(
            frequency_hz=self.frequency_hz,
            response=self.response,
            outputs=self.outputs,
            input_name=self.input_name,
            units=self.units,
        )

    def compare(self, analytic, threshold: float = 0.01) -> dict:
        """Largest deviation from an analytic response where ``|H| > threshold * max|H|``.

        Args:
            analytic: :class:`platvib.analysis.frf.FrequencyResponse` on the same grid and outputs.
            threshold: Fraction of each output's peak below which points are not compared.

        Returns:
            ``{"max_rel_error", "max_phase_error_deg", "per_output": {name: {...}}}`` with the
            magnitude error ``||H_s| - |H_a|| / |H_a|`` and phase error ``|arg(H_s / H_a)|``.
        """
        if not np.allclose(analytic.frequency_hz, self.frequency_hz):
            raise ArgumentError("the analytic response is on another grid", field="analytic")
        per = {}
        for i, name in enumerate(self.outputs):
            ha = analytic.response[analytic._index(name)]
            hs = self.response[i]
            mag = np.abs(ha)
            mask = mag > threshold * mag.max()
            rel = np.abs(np.abs(hs) - mag)[mask] / mag[mask]
            ph = np.degrees(np.abs(np.angle(hs[mask] / ha[mask])))
            pk_a = float(self.frequency_hz[np.argmax(mag)])
            pk_s = float(self.frequency_hz[np.argmax(np.abs(hs))])
            per[name] = {
                "max_rel_error": float(rel.max()) if rel.size else 0.0,
                "max_phase_error_deg": float(ph.max()) if ph.size else 0.0,
                "compared": int(mask.sum()),
                "peak_hz_analytic": pk_a,
                "peak_hz_simulated": pk_s,
                "max_harmonic_ratio": float(self.harmonics[i].max(initial=0.0)),
            }
        return {
            "max_rel_error": max(p["max_rel_error"] for p in per.values()),
            "max_phase_error_deg": max(p["max_phase_error_deg"] for p in per.values()),
            "per_output": per,
        }


def settling_time(sim: Simulator, tolerance: float) -> float:
    """Time for the slowest mode to decay to ``tolerance`` of its amplitude [s].

    Raises:
        UnstableError: a mode does not decay (undamped or unstable): no steady state.
    """
    if not sim.slowest_decay > 1e-9:
        raise UnstableError(
            f"a mode does not decay (slowest decay rate {sim.slowest_decay:.3g} 1/s): "
            "no steady state to estimate",
            field="model",
        )
    return math.log(1.0 / tolerance) / sim.slowest_decay


def sinestream_steps(
    frequency_hz: Sequence[float] | np.ndarray,
    settling_time_s: float,
    *,
    steps_per_period: int = 32,
    max_step_s: float = 2e-3,
    ramp_periods: float = 2.0,
    estimation_periods: int = 4,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The step plan of :func:`sinestream`, per frequency, before any simulation.

    Args:
        frequency_hz: Frequencies [Hz].
        settling_time_s: Settling time of the slowest mode [s] (:func:`settling_time`).
        steps_per_period: Steps per input period (at least).
        max_step_s: Largest step [s].
        ramp_periods: Periods of the amplitude ramp.
        estimation_periods: Periods of the DFT.

    Returns:
        ``(steps_per_period, settling_periods, steps)`` per frequency as floats (exact
        integers where they fit; the total ``steps.sum()`` is the work of the estimate:
        ``(ramp + settling + estimation periods) * steps per period``).
    """
    freq = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    with np.errstate(over="ignore", invalid="ignore"):
        per_period = steps_per_period * np.maximum(
            1.0, np.ceil((1.0 / freq) / (steps_per_period * max_step_s))
        )
        n_settle = np.maximum(1.0, np.ceil(settling_time_s * freq))
        steps = (ramp_periods + n_settle + estimation_periods) * per_period
    return per_period, n_settle, np.round(steps)


def sinestream(
    lin: LinearModel,
    frequency_hz: Sequence[float] | np.ndarray,
    *,
    outputs: Sequence[str] | str = ("ee_z",),
    amplitude_m: float = 1e-5,
    linear: bool = False,
    steps_per_period: int = 32,
    max_step_s: float = 2e-3,
    ramp_periods: float = 2.0,
    estimation_periods: int = 4,
    settle_tolerance: float = 1e-3,
    harmonics: int = 3,
    order: int = 4,
    simulator: Simulator | None = None,
    max_total_steps: int = MAX_SINESTREAM_STEPS,
) -> SinestreamResult:
    """Estimate the frequency response by simulated sine responses, one frequency at a time.

    Args:
        lin: The linear model at the configuration (the nonlinear model is built around it).
        frequency_hz: Frequencies [Hz].
        outputs: Output names.
        amplitude_m: Input displacement amplitude [m].
        linear: Simulate the linear model (exact discretisation) instead of the nonlinear one.
        steps_per_period: Steps per period of the input (at least; more below
            ``1 / (steps_per_period * max_step_s)``).
        max_step_s: Largest step [s].
        ramp_periods: Periods of the smooth amplitude ramp.
        estimation_periods: Whole periods of the DFT.
        settle_tolerance: Decay of the slowest mode required before estimating.
        harmonics: Number of higher harmonics to report (2nd, 3rd, ...).
        order: Order of the exponential Adams-Bashforth scheme for the nonlinear remainder.
        simulator: A :class:`Simulator` of ``lin`` to reuse.
        max_total_steps: Refuse (before simulating) a plan of more integration steps over
            all frequencies (:func:`sinestream_steps`).

    Returns:
        The estimate with harmonics.

    Raises:
        ArgumentError: a parameter out of range, or a plan beyond ``max_total_steps`` or
            beyond the memory of one run (:meth:`Simulator.max_steps`).
    """
    started = time.perf_counter()
    names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    freq = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    if freq.size == 0 or not np.all(np.isfinite(freq)) or np.any(freq <= 0):
        raise ArgumentError("frequencies must be finite and > 0", field="frequency_hz")
    _check_positive("amplitude_m", amplitude_m)
    _check_positive("max_step_s", max_step_s)
    _check_finite("ramp_periods", ramp_periods)
    if ramp_periods < 0:
        raise ArgumentError(f"need >= 0, got {ramp_periods}", field="ramp_periods")
    if not isinstance(steps_per_period, (int, np.integer)) or steps_per_period < 8:
        raise ArgumentError(
            f"need an integer >= 8, got {steps_per_period!r}", field="steps_per_period"
        )
    if not isinstance(estimation_periods, (int, np.integer)) or estimation_periods < 1:
        raise ArgumentError(
            f"need an integer >= 1, got {estimation_periods!r}", field="estimation_periods"
        )
    if not 0 < settle_tolerance < 1:
        raise ArgumentError(
            f"need 0 < tolerance < 1, got {settle_tolerance}", field="settle_tolerance"
        )
    sim = simulator if simulator is not None else Simulator(lin)
    lin.output_map(names)  # unknown names raise OutputError before any simulation
    t_settle = settling_time(sim, settle_tolerance)
    plan_pp, plan_settle, plan_steps = sinestream_steps(
        freq,
        t_settle,
        steps_per_period=steps_per_period,
        max_step_s=max_step_s,
        ramp_periods=ramp_periods,
        estimation_periods=estimation_periods,
    )
    total_steps = float(plan_steps.sum())
    if not total_steps <= max_total_steps:
        raise ArgumentError(
            f"{total_steps:.3g} integration steps over {freq.size} frequencies exceed "
            f"{max_total_steps:.3g}: fewer or lower frequencies or a larger settle_tolerance",
            field="frequency_hz",
        )
    cap = sim.max_steps(len(names))
    if not float(plan_steps.max()) <= cap:
        raise ArgumentError(
            f"{float(plan_steps.max()):.3g} steps at one frequency exceed one run's "
            f"{cap:.3g}: a larger max_step_s or settle_tolerance",
            field="frequency_hz",
        )
    resp = np.zeros((len(names), freq.size), dtype=complex)
    harm = np.zeros((len(names), freq.size, harmonics))
    settle_periods = np.zeros(freq.size, dtype=int)
    steps_used = np.zeros(freq.size)
    for j, f_hz in enumerate(freq):
        period = 1.0 / f_hz
        per_period = int(plan_pp[j])
        h = period / per_period
        n_settle = int(plan_settle[j])
        excitation = Sine(amplitude_m, f_hz, ramp_s=ramp_periods * period)
        steps = int(plan_steps[j])
        first = steps - estimation_periods * per_period
        result = sim.run(
            excitation,
            steps * h,
            h,
            outputs=names,
            linear=linear,
            order=order,
            record_from=first,
        )
        t = result.time_s[first:steps]
        basis = np.exp(-1j * TWO_PI * f_hz * np.outer(np.arange(1, harmonics + 2), t))
        x1 = 2.0 / t.size * (basis[0] @ result.input[first:steps, 0])
        if abs(x1) == 0:
            raise EstimationError("zero input over the estimation window", field="amplitude_m")
        for i, name in enumerate(names):
            y = result.outputs[name][first:steps]
            coeffs = 2.0 / t.size * (basis @ y)
            resp[i, j] = coeffs[0] / x1
            harm[i, j] = np.abs(coeffs[1:]) / max(abs(coeffs[0]), 1e-300)
        settle_periods[j] = n_settle
        steps_used[j] = h
    return SinestreamResult(
        frequency_hz=freq,
        response=resp,
        harmonics=harm,
        outputs=names,
        input_name=lin.input_name,
        units=tuple(lin.output_units(n) for n in names),
        amplitude_m=float(amplitude_m),
        settling_periods=settle_periods,
        step_s=steps_used,
        linear=linear,
        seconds=time.perf_counter() - started,
    )


def solve_ivp_sinestream(
    lin: LinearModel,
    frequency_hz: Sequence[float] | np.ndarray,
    *,
    outputs: Sequence[str] = ("ee_z",),
    amplitude_m: float = 1e-5,
    ramp_periods: float = 2.0,
    estimation_periods: int = 4,
    settle_tolerance: float = 1e-3,
    samples_per_period: int = 32,
    method: str = "RK45",
    rtol: float = 1e-8,
    atol: float = 1e-14,
) -> np.ndarray:
    """The plain alternative: a sinestream of the linear model with ``scipy.integrate.solve_ivp``.

    Same ramp, settling and DFT as :func:`sinestream`; for the benchmark and as a
    cross-library check. Returns the first-harmonic response, shape ``(outputs, freqs)``.
    """
    from scipy.integrate import solve_ivp

    sim = Simulator(lin)
    a, b = sim.A, sim.B
    rows, direct = lin.output_map(list(outputs))
    n = lin.n
    t_settle = settling_time(sim, settle_tolerance)
    freq = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    resp = np.zeros((len(outputs), freq.size), dtype=complex)
    for j, f_hz in enumerate(freq):
        period = 1.0 / f_hz
        n_settle = max(1, math.ceil(t_settle * f_hz))
        excitation = Sine(amplitude_m, f_hz, ramp_s=ramp_periods * period)
        start = (ramp_periods + n_settle) * period
        t_eval = start + np.arange(estimation_periods * samples_per_period) * (
            period / samples_per_period
        )

        def rhs(t, z, excitation=excitation):
            return a @ z + b @ excitation(t)

        options = {"jac": a} if method in ("Radau", "BDF", "LSODA") else {}
        sol = solve_ivp(
            rhs,
            (0.0, t_eval[-1]),
            np.zeros(2 * n),
            method=method,
            t_eval=t_eval,
            rtol=rtol,
            atol=atol,
            **options,
        )
        x = excitation(sol.t)[:, 0]
        basis = np.exp(-1j * TWO_PI * f_hz * sol.t)
        x1 = basis @ x
        y = rows @ sol.y[:n] + direct[:, None] * x[None]
        resp[:, j] = (y @ basis) / x1
    return resp


# --------------------------------------------------------------------------- geometry
