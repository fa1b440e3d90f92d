"""The sample loop shared by the closed-loop simulations (fixed pose and moving arm).

Between two samples the plant is integrated by the exponential integrator of
:mod:`platvib.apps.simulate`: the linear model of the current configuration with the
actuator lag, ``y' = A y + B_u u + B_xi xi + B_p p`` (``u`` held, the ground ``xi`` and
the probe torques ``p`` cubic over the step), exactly, and the nonlinear remainder
``R = a(y) - (A y + ...)[accelerations]`` by the fourth-order exponential Adams-Bashforth
history. When the configuration changes (a new segment of a moving arm) the history's
remainders are recomputed against the new linear part, so the scheme stays consistent.
The accelerometer signals read the nonlinear acceleration (their linear rows plus the
remainder).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from platvib.apps.control.designs import ClippedSkyhook
from platvib.apps.control.loop import DiscreteController
from platvib.apps.control.plant import ShapedPlant
from platvib.errors import ArgumentError, UnstableError

__all__ = [
    "MIN_RATE_PER_BAND_TOP",
    "Loop",
    "Segment",
    "check_sample_rate",
    "discrete_matrices",
    "psd_factor",
    "run_segments",
    "sampled_plant",
    "tustin",
    "van_loan",
]


#: The simulated loop integrates the plant over a sample with the ground cubic in time: it
#: follows the floor only when the sample rate is at least this many times the band's top.
MIN_RATE_PER_BAND_TOP = 4.0


def check_sample_rate(sample_rate: float, band_hz) -> None:
    """Refuse a time-domain simulation whose sample rate cannot follow the floor's band.

    Args:
        sample_rate: The controller's sample rate [Hz].
        band_hz: The floor's band ``(low, high)`` [Hz].

    Raises:
        ArgumentError: the rate is below ``MIN_RATE_PER_BAND_TOP`` times the band's top.
    """
    need = MIN_RATE_PER_BAND_TOP * float(band_hz[1])
    if not sample_rate >= need:
        raise ArgumentError(
            f"the {sample_rate:g} Hz sample rate cannot follow the floor's band to "
            f"{band_hz[1]:g} Hz in a simulation (the ground is integrated as a cubic over a "
            f"sample): it needs at least {need:g} Hz; the sampled loop's linear figures "
            "(without simulate=) hold at any rate",
            field="duration_s",
        )


def psd_factor(cov: np.ndarray) -> np.ndarray:
    """A factor ``L`` with ``L L' = cov`` of a positive semi-definite covariance: Cholesky's
    (lower triangular) when it exists, else (a tiny or rank-deficient one) by its
    eigenvalues, negative rounding clipped to 0.

    Args:
        cov: Symmetric positive semi-definite matrix.
    """
    sym = 0.5 * (cov + cov.T)
    try:
        return np.linalg.cholesky(sym + 1e-300 * np.eye(len(sym)))
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(sym)
        return v * np.sqrt(np.clip(w, 0.0, None))


def tustin(ctrl, h: float) -> tuple[np.ndarray, ...]:
    """Tustin discretisation ``xc+ = Ad xc + Bd y``, ``u = Cd xc + Dd y``.

    scipy's ``cont2discrete(..., method="bilinear")`` (the generalised bilinear transform
    with ``alpha = 1/2``): ``Ad = (I - A h/2)^-1 (I + A h/2)``, ``Bd = (I - A h/2)^-1 B h``,
    ``Cd = C (I - A h/2)^-1``, ``Dd = D + C Bd / 2``. It costs about 0.4 ms for an 8-state
    controller (a hand-written copy took 0.05 ms), paid once per segment of a simulation.

    Args:
        ctrl: The continuous controller.
        h: Sample interval [s].
    """
    from scipy.signal import cont2discrete

    if ctrl.A.shape[0] == 0:
        return ctrl.A, ctrl.B, ctrl.C, ctrl.D
    ad, bd, cd, dd, _ = cont2discrete((ctrl.A, ctrl.B, ctrl.C, ctrl.D), h, method="bilinear")
    return ad, bd, cd, dd


def discrete_matrices(ctrl, h: float) -> tuple[np.ndarray, ...]:
    """``(Ad, Bd, Cd, Dd)`` of a controller run at the interval ``h``: a
    :class:`~platvib.apps.control.loop.DiscreteController`'s own (designed at ``h``), else
    Tustin's rule on the continuous one.

    Args:
        ctrl: The controller.
        h: Sample interval [s].

    Raises:
        ArgumentError: a discrete controller designed for another interval.
    """
    if isinstance(ctrl, DiscreteController):
        if abs(ctrl.sample_s - h) > 1e-12 * h:
            raise ArgumentError(
                f"the controller was designed at {ctrl.sample_s:g} s, the loop runs at {h:g} s",
                field="controller",
            )
        return ctrl.A + ctrl.E @ ctrl.C, ctrl.B + ctrl.E @ ctrl.D, ctrl.C, ctrl.D
    return tustin(ctrl, h)


def van_loan(a: np.ndarray, bqb: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(e^{Ah}, int_0^h e^{As} BQB' e^{A's} ds)``: exact discretisation of white noise.

    Kept by hand: neither scipy's ``cont2discrete`` nor python-control's ``sample_system``
    discretises a noise intensity.

    Van Loan's block exponential over a sub-interval ``h / 2^s`` short enough that
    ``||A|| h / 2^s <= 1`` (the block holds ``e^{-A h}``, which overflows or cancels when
    a fast mode is sampled slowly), then doubled ``s`` times:
    ``Phi(2t) = Phi(t)^2``, ``Q(2t) = Phi(t) Q(t) Phi(t)' + Q(t)`` (sums of positive
    terms, no cancellation).

    Args:
        a: State matrix.
        bqb: Input noise intensity ``B Q B'``.
        h: Interval [s].
    """
    from scipy.linalg import expm

    k = a.shape[0]
    norm = float(np.abs(a).sum(axis=1).max()) if k else 0.0
    steps = max(0, math.ceil(math.log2(norm * h))) if norm * h > 1.0 else 0
    t = h / 2.0**steps
    van = np.zeros((2 * k, 2 * k))
    van[:k, :k] = -a
    van[:k, k:] = bqb
    van[k:, k:] = a.T
    ex = expm(van * t)
    phi = ex[k:, k:].T
    q = phi @ ex[:k, k:]
    for _ in range(steps):
        q = phi @ q @ phi.T + q
        phi = phi @ phi
    return phi, 0.5 * (q + q.T)


def sampled_plant(shaped, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, Gamma, Q_d)``: the shaped plant sampled at ``h``, ``Z+ = Phi Z + Gamma u + w``.

    The command held over the sample (zero-order hold): ``Gamma`` is scipy's
    ``cont2discrete(..., method="zoh")``; the white ground velocity by Van Loan
    (:func:`van_loan`: scipy has no noise discretisation), ``w`` of covariance ``Q_d``.

    Args:
        shaped: The plant on the floor (``A``, ``B_u``, ``B_w``, ``velocity_psd``).
        h: Sample interval [s].
    """
    from scipy.signal import cont2discrete

    nz, m = shaped.A.shape[0], shaped.B_u.shape[1]
    phi, qd = van_loan(shaped.A, 0.5 * shaped.velocity_psd * shaped.B_w @ shaped.B_w.T, h)
    no_out = (np.zeros((0, nz)), np.zeros((0, m)))
    gam = cont2discrete((shaped.A, shaped.B_u, *no_out), h, method="zoh")[1]
    return phi, gam, 0.5 * (qd + qd.T)


class Loop:
    """The discretised plant + actuator at one configuration.

    The step uses the simulator's phi functions (:mod:`platvib.apps.simulate.integrator`):
    the held command's ``h phi_1 B_u`` is scipy's ``cont2discrete(..., "zoh")`` input matrix
    (to 1e-12, tested), computed with them; the cubic ground and the remainder's history
    need ``phi_2 .. phi_4``, which scipy does not provide.

    Args:
        shaped: The plant on the floor (its core plant is discretised).
        h: Sample interval [s].
        linear: Drop the nonlinear remainder.
        probe_dofs: Free DOF indices that take a probe torque (observer excitation).
    """

    def __init__(self, shaped: ShapedPlant, h: float, linear: bool, probe_dofs=()):
        from platvib.apps.simulate.integrator import INPUT_NODES, phi_functions, weights

        core = shaped.core
        self.core, self.h, self.linear, self.shaped = core, h, linear, shaped
        n, m = core.n, core.m
        self.n, self.m = n, m
        self.lag = not core.actuator.ideal
        self.minv_g = np.linalg.solve(core.lin.M, core.G)
        e = np.zeros((n, len(probe_dofs)))
        for i, dof in enumerate(probe_dofs):
            e[dof, i] = 1.0
        self.probe_map = e  # generalised force per unit probe torque
        self.minv_e = np.linalg.solve(core.lin.M, e)
        b_p = np.zeros((core.states, e.shape[1]))
        b_p[n : 2 * n] = self.minv_e
        phis = phi_functions(core.A, h, 4)
        self.phi0 = phis[0]
        w = weights(phis, h, INPUT_NODES)
        self.w_in = [wi @ core.B_xi for wi in w]
        self.w_probe = [wi @ b_p for wi in w]
        self.gamma = h * phis[1] @ core.B_u
        self.w_r = [wi[:, n : 2 * n] for wi in weights(phis, h, [0.0, -1.0, -2.0, -3.0])]
        self.a_low = core.A[n : 2 * n, : 2 * n]
        self.b_low = core.B_xi[n : 2 * n]
        self.nodes = np.asarray(INPUT_NODES)

    def linear_acc(self, y, ug, f, p) -> np.ndarray:
        """The linear model's free-DOF accelerations [m/s^2, rad/s^2].

        Args:
            y: Plant state ``(z, f)``.
            ug: Ground ``(x, x', x'')``.
            f: Actuator forces [N].
            p: Probe torques [N m].
        """
        out = self.a_low @ y[: 2 * self.n] + self.b_low @ ug + self.minv_g @ f
        return out + self.minv_e @ p if p.size else out


def _sensor_maps(core, ctrl):
    """Rows of the controller's inputs on ``(z, f)``, on the command, on the ground, on the
    accelerations (for the nonlinear remainder) and their noise densities.

    Args:
        core: The plant (:class:`~platvib.apps.control.plant.ActivePlant`).
        ctrl: The controller (a :class:`~platvib.apps.control.loop.Controller` or
            :class:`ClippedSkyhook`).
    """
    if isinstance(ctrl, ClippedSkyhook):
        names = [f"platform_vel:{j}" for j in range(core.m)] + [
            f"rel_vel:{j}" for j in range(core.m)
        ]
        noise = np.zeros(len(names))
    else:
        names, noise = list(ctrl.inputs), np.asarray(ctrl.noise)
    if not names:
        z = np.zeros((0, core.states))
        return z, np.zeros((0, core.m)), np.zeros((0, 3)), np.zeros((0, core.n)), noise
    c, d, e = core.signals(names)
    return c, d, e, core.acceleration_rows(names), noise


class Segment:
    """The discretised plant and its controller over a run of samples (one configuration).

    Args:
        loop: The plant at the segment's configuration.
        ctrl: The controller (None: chosen when the segment starts, see :func:`run_segments`).
        first: First sample.
        last: One past the last sample.
        profile: Ground ``t -> (x, x', x'')``.
        probe: Probe torques ``t -> (len(t), p)`` [N m] or None.
    """

    def __init__(self, loop: Loop, ctrl, first: int, last: int, profile, probe=None):
        h = loop.h
        self.loop, self.first, self.last = loop, first, last
        t_nodes = (np.arange(first, last)[:, None] + loop.nodes[None, :]) * h
        ug_nodes = profile(t_nodes)  # (samples, 4, 3)
        self.ug = ug_nodes[:, 0]
        self.forced = sum(ug_nodes[:, i] @ w.T for i, w in enumerate(loop.w_in))
        p = loop.probe_map.shape[1]
        self.probe = np.zeros((last - first, p))
        if probe is not None and p:
            nodes = probe(t_nodes.ravel()).reshape(last - first, 4, p)
            self.probe = nodes[:, 0]
            self.forced = self.forced + sum(nodes[:, i] @ w.T for i, w in enumerate(loop.w_probe))
        self.ctrl = None
        if ctrl is not None:
            self.set_controller(ctrl)

    def set_controller(self, ctrl) -> None:
        """Use ``ctrl`` over this segment (its sensor rows and discretisation).

        Args:
            ctrl: The controller.
        """
        self.ctrl = ctrl
        self.c_y, self.d_y, self.e_y, self.acc_y, self.noise = _sensor_maps(self.loop.core, ctrl)
        self.semi = isinstance(ctrl, ClippedSkyhook)
        self.tustin = None if self.semi else discrete_matrices(ctrl, self.loop.h)
        self.applied = None  # the applied command into the controller state (anti-windup)
        if isinstance(ctrl, DiscreteController):
            self.tustin = (ctrl.A, ctrl.B, ctrl.C, ctrl.D)
            self.applied = ctrl.E


def run_segments(
    segments: list[Segment],
    profile,
    steps: int,
    accel: Callable | None,
    rng,
    *,
    choose: Callable | None = None,
    observe: Callable | None = None,
    noise: bool = True,
) -> dict:
    """The sample loop over consecutive segments; returns the recorded arrays.

    Long because it is the hot loop: its locals are bound once per segment, not looked up
    on an object at every sample.

    Args:
        segments: The segments, consecutive from sample 0 to ``steps``.
        profile: The ground input (for the last sample).
        steps: Samples.
        accel: ``(k, y, ground, force, probe) -> free-DOF accelerations`` of the nonlinear
            dynamics, or None (linear).
        rng: Generator of the sensor noise (drawn once for the whole record).
        choose: ``(j, segment) -> controller`` called when segment ``j`` starts (the
            observer schedule), or None (the segments' own controllers).
        observe: ``(k, measurements, probe) -> None`` called every sample (an observer).
        noise: Add the sensor noise.
    """
    loop0 = segments[0].loop
    core, n, m = loop0.core, loop0.n, loop0.m
    limit = core.actuator.force_limit
    if choose is not None:
        segments[0].set_controller(choose(0, segments[0]))
    y = np.zeros(loop0.phi0.shape[0])
    xc = np.zeros(0 if segments[0].semi else segments[0].tustin[0].shape[0])
    sigma = segments[0].noise * math.sqrt(core.actuator.sample_rate / 2.0)
    draws = rng.standard_normal((steps, sigma.size)) * sigma * (1.0 if noise else 0.0)
    states = np.zeros((steps + 1, y.size))
    command = np.zeros((steps + 1, m))
    past: list[tuple] = []  # (nonlinear acc, y, ug, f, p) of the last 4 samples
    rhist = [np.zeros(n) for _ in range(4)]
    saturated = 0
    u_prev = np.zeros(m)
    chosen = []
    for j, seg in enumerate(segments):
        if choose is not None and j:
            seg.set_controller(choose(j, seg))
        chosen.append(seg.ctrl)
        loop = seg.loop
        phi0, gamma, w_r = loop.phi0, loop.gamma, loop.w_r
        c_y, d_y, acc_y = seg.c_y, seg.d_y, seg.acc_y
        meas_ext = seg.ug @ seg.e_y.T + draws[seg.first : seg.last]
        ad, bd, cd, dd = seg.tustin or (None,) * 4
        applied = seg.applied
        if past:  # a new linear part: the history's remainders against it
            rhist = [a - loop.linear_acc(*rest) for a, *rest in past] + rhist[len(past) :]
        for i, k in enumerate(range(seg.first, seg.last)):
            f = y[2 * n :] if loop.lag else u_prev
            p = seg.probe[i]
            meas = c_y @ y + d_y @ u_prev + meas_ext[i]
            if accel is not None:
                acc = accel(k, y, seg.ug[i], f, p)
                past = [(acc, y, seg.ug[i], f, p)] + past[:3]
                rhist = [acc - loop.linear_acc(y, seg.ug[i], f, p)] + rhist[:3]
                meas = meas + acc_y @ rhist[0]
            if observe is not None:
                observe(k, meas, p)
            if seg.semi:
                u = seg.ctrl.force(meas[:m], meas[m:], m)
            else:
                u = cd @ xc + dd @ meas
                xc = ad @ xc + bd @ meas
            clipped = np.clip(u, -limit, limit)
            if applied is not None:
                xc = xc + applied @ clipped
            saturated += bool(np.any(clipped != u))
            u_prev = clipped
            command[k] = clipped
            y_next = phi0 @ y + gamma @ clipped + seg.forced[i]
            if accel is not None:
                y_next += sum(w @ r for w, r in zip(w_r, rhist))
            y = y_next
            states[k + 1] = y
            if k % 2048 == 0 and not np.all(np.isfinite(y)):
                raise UnstableError("the closed-loop simulation diverged", field="duration_s")
    command[steps] = command[steps - 1]
    h = loop0.h
    ug_all = np.vstack([seg.ug for seg in segments] + [profile(np.array([steps * h]))])
    return {
        "states": states,
        "ground_all": ug_all,
        "command": command,
        "force": states[:, 2 * n :] if loop0.lag else command,
        "stroke": states[:, :n] @ core.mount_rows.T,
        "time": np.arange(steps + 1) * h,
        "ground": ug_all[:, 0],
        "saturated": saturated / steps,
        "controllers": chosen,
    }
