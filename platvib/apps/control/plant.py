"""The active isolator as a state-space extension of the linear model.

The linear model ``M q'' + C q' + K q = b_k x + b_c x' + b_m x''`` (free DOFs ``q``,
ground displacement ``x``) gets one actuator force ``f_j`` per mount, in parallel with
the isolator: between the unsprung body and the platform, along the mount, so that it
enters as the generalised force ``G f`` (``G = e_{z_s}`` for one mount; ``T_j^T`` on
``(z_s, pitch_s, roll_s)`` for mount ``j`` of a rocking platform, with
``T_j = [1, -x_j, y_j]``). The force follows its command ``u`` through a first-order lag
``f' = omega_a (u - f)`` (``omega_a = 2 pi bandwidth``; none for an ideal actuator).

The core plant has the state ``X = (q, q', f)`` and the inputs ``u`` (commands), the
ground ``xi = (x, x', x'')`` and the sensor noise ``nu``. On an ISO 8608 floor the ground
velocity is white (the displacement PSD falls as ``n^-2``): ``x = W(s)/s w`` with white
``w`` of one-sided PSD ``S_v = (2 pi)^2 G_d(n0) n0^2 v`` [m^2/s^2/Hz], and ``W(s)`` the
band of the statistics: a second-order Butterworth high-pass at ``f_lo`` times a
second-order Butterworth low-pass at ``f_hi`` (default 1-100 Hz, the band of the passive
isolator design). :meth:`ActivePlant.shaped` appends those four filter states, so that
every RMS figure is an H2 norm (one Lyapunov equation) and the LQG design is H2-optimal
on that floor.

Signals (rows on ``X`` and ``u`` plus a direct term on ``xi``), see :meth:`ActivePlant.signal`:
``tool`` (ee_z displacement), ``tool_acc``, ``force:j``, ``stroke:j`` (isolator
deflection at mount j), ``platform_acc:j`` and ``platform_vel:j`` (absolute, at mount j),
``sprung_com_acc`` (vertical acceleration of the sprung assembly's centre of mass),
``joint:NAME`` (encoder), ``rel_vel:j`` (deflection rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from platvib.analysis.linear import LinearModel
from platvib.constants import TWO_PI
from platvib.errors import ArgumentError
from platvib.model.actuator import Actuator

__all__ = [
    "DEFAULT_BAND_HZ",
    "ActivePlant",
    "ShapedPlant",
    "floor_filter",
    "velocity_psd",
]

#: Band of the statistics [Hz]: the Butterworth band W(s) of the ground.
DEFAULT_BAND_HZ = (1.0, 100.0)
#: Reference spatial frequency of ISO 8608 [cycles/m].
_ISO_N0 = 0.1


def velocity_psd(psd) -> float:
    """One-sided PSD of the ground velocity of an ISO 8608 floor [m^2/s^2/Hz] (white).

    Args:
        psd: :class:`platvib.analysis.excitation.ISO8608PSD` with waviness 2.

    Raises:
        ArgumentError: not an ISO 8608 floor of waviness 2 (its velocity is not white).
    """
    gd = getattr(psd, "gd_n0", None)
    if gd is None or getattr(psd, "waviness", None) != 2.0:
        raise ArgumentError(
            "the H2 design needs an ISO 8608 floor (displacement PSD ~ n^-2: white velocity)",
            field="psd",
        )
    return TWO_PI**2 * gd * _ISO_N0**2 * psd.speed


def floor_filter(band_hz=DEFAULT_BAND_HZ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shaping filter ``x = W(s)/s w``: ``g' = A g + B w``, ``(x, x', x'') = E g``.

    ``W`` = Butterworth low-pass (2nd order, ``f_hi``) then ``s/(s^2 + sqrt2 w1 s + w1^2)``
    (the 2nd-order high-pass at ``f_lo`` times the integrator ``1/s``). States
    ``g = (p, p', r, r')``: ``p'' + sqrt2 w2 p' + w2^2 p = w2^2 w``,
    ``r'' + sqrt2 w1 r' + w1^2 r = p``, ``x = r'``. Relative degree 3: x, x', x'' have no
    direct term in w.

    The transfer is scipy's ``butter(2, ..., analog=True)`` low-pass times its high-pass over
    ``s`` (to 1e-12: ``tests/test_control_discretisation.py``). The realisation is written
    out rather than taken from ``butter(..., output="ss")`` (its states scaled by ``w^2``):
    these states are the ground's own (``p`` a velocity [m/s]), and the seeded floor records
    of the simulations are drawn on them, so another realisation would change every seeded
    ground record.

    Args:
        band_hz: ``(f_lo, f_hi)`` [Hz].

    Returns:
        ``(A 4x4, B 4x1, E 3x4)``.
    """
    lo, hi = (float(v) for v in band_hz)
    if not (0 < lo < hi and math.isfinite(hi)):
        raise ArgumentError(f"need 0 < f_lo < f_hi, got {band_hz}", field="band_hz")
    w1, w2 = TWO_PI * lo, TWO_PI * hi
    r2 = math.sqrt(2.0)
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-(w2**2), -r2 * w2, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [1.0, 0.0, -(w1**2), -r2 * w1],
        ]
    )
    b = np.array([[0.0], [w2**2], [0.0], [0.0]])
    x_row = np.array([0.0, 0.0, 0.0, 1.0])
    e = np.vstack([x_row, x_row @ a, x_row @ a @ a])
    return a, b, e


@dataclass(frozen=True, eq=False)
class ActivePlant:
    """The linear model with its actuators and sensors (see the module docstring).

    Build with :meth:`from_linear`.

    Attributes:
        lin: The linear model.
        actuator: Actuator and sensor figures.
        G: Generalised force per unit actuator force, ``n x m``.
        A: Core state matrix over ``X = (q, q', f)``.
        B_u: Command input matrix.
        B_xi: Ground input matrix on ``(x, x', x'')``.
        mount_rows: ``m x n`` isolator deflection per mount on ``q``.
        unsprung_rows: ``m x n`` absolute unsprung motion at the mounts on ``q``.
        unsprung_direct: ``m`` direct term of the ground on that motion.
    """

    lin: LinearModel
    actuator: Actuator
    G: np.ndarray
    A: np.ndarray
    B_u: np.ndarray
    B_xi: np.ndarray
    mount_rows: np.ndarray
    unsprung_rows: np.ndarray
    unsprung_direct: np.ndarray
    _minv: np.ndarray = field(repr=False, default=None)

    @classmethod
    def from_linear(cls, lin: LinearModel, actuator: Actuator | None = None) -> ActivePlant:
        """The plant of a linear model with an isolator.

        Args:
            lin: The linear model (isolated variant).
            actuator: Actuator and sensors (default: the model's ``[isolator.actuator]``,
                else :class:`~platvib.model.actuator.Actuator` defaults).

        Raises:
            ArgumentError: the model has no isolator.
        """
        iso = lin.spec.isolator
        if iso is None:
            raise ArgumentError(
                "active isolation needs an [isolator] (the actuator acts across it)",
                file=lin.spec.source,
                field="isolator",
            )
        act = actuator or iso.actuator or Actuator()
        mount, unsprung, direct = _mount_geometry(lin)
        g = mount.T  # the force along a mount does work on its deflection
        n, m = lin.n, g.shape[1]
        minv = np.linalg.inv(lin.M)
        lag = 0 if act.ideal else m
        a = np.zeros((2 * n + lag, 2 * n + lag))
        a[: 2 * n, : 2 * n] = lin.first_order()
        b_u = np.zeros((2 * n + lag, m))
        if lag:
            wa = TWO_PI * act.bandwidth
            a[n : 2 * n, 2 * n :] = minv @ g
            a[2 * n :, 2 * n :] = -wa * np.eye(m)
            b_u[2 * n :] = wa * np.eye(m)
        else:
            b_u[n : 2 * n] = minv @ g
        b_xi = np.zeros((2 * n + lag, 3))
        b_xi[n : 2 * n] = minv @ np.column_stack([lin.b_k, lin.b_c, lin.b_m])
        return cls(lin, act, g, a, b_u, b_xi, mount, unsprung, direct, minv)

    # ------------------------------------------------------------------ sizes
    @property
    def n(self) -> int:
        """Free DOFs of the mechanics."""
        return self.lin.n

    @property
    def m(self) -> int:
        """Actuators (one per mount)."""
        return self.G.shape[1]

    @property
    def states(self) -> int:
        """Core states ``(q, q', f)``."""
        return self.A.shape[0]

    # ------------------------------------------------------------------ signals
    def _q(self, rows: np.ndarray) -> np.ndarray:
        """Rows on q as rows on X."""
        out = np.zeros((rows.shape[0], self.states))
        out[:, : self.n] = rows
        return out

    def _v(self, rows: np.ndarray) -> np.ndarray:
        """Rows on q' as rows on X."""
        out = np.zeros((rows.shape[0], self.states))
        out[:, self.n : 2 * self.n] = rows
        return out

    def _acc(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows on q'' as (rows on X, on u, on xi): ``q'' = (A X + B_u u + B_xi xi)[n:2n]``."""
        sl = slice(self.n, 2 * self.n)
        return rows @ self.A[sl], rows @ self.B_u[sl], rows @ self.B_xi[sl]

    def signal(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A signal as ``(c on X, d on u, e on xi)``: ``s = c X + d u + e (x, x', x'')``.

        Args:
            name: ``tool``, ``tool_acc``, ``sprung_com_acc``, ``force:j``, ``stroke:j``,
                ``rel_vel:j``, ``platform_vel:j``, ``platform_acc:j`` (j = 0 ... m-1) or
                ``joint:NAME``.

        Raises:
            ArgumentError: an unknown signal.
        """
        n, lin = self.n, self.lin
        z3 = np.zeros(3)
        zu = np.zeros(self.m)
        base, _, idx = name.partition(":")
        if name in ("tool", "tool_acc"):
            rows, direct = lin.output_map(["ee_z"])
            if name == "tool":
                return self._q(rows)[0], zu, np.array([direct[0], 0.0, 0.0])
            c, d, e = self._acc(rows)
            return c[0], d[0], e[0] + np.array([0.0, 0.0, direct[0]])
        if name == "sprung_com_acc":
            i_s = lin.dof_names.index("z_s")
            free = [lin.dof_names.index(f) for f in lin.free_names]
            row = lin.M_full[i_s, free][None] / lin.M_full[i_s, i_s]
            c, d, e = self._acc(row)
            prescribed = [i for i in range(len(lin.dof_names)) if i not in free]
            # prescribed DOFs (z_u following the ground) accelerate with x''
            shape = np.ones(1) if lin.P is None else np.asarray(lin.P, dtype=float).sum(axis=1)
            extra = lin.M_full[i_s, prescribed] @ shape[: len(prescribed)] if prescribed else 0
            return c[0], d[0], e[0] + np.array([0.0, 0.0, extra / lin.M_full[i_s, i_s]])
        if base == "joint" and idx in lin.free_names:
            row = np.zeros((1, n))
            row[0, lin.free_names.index(idx)] = 1.0
            return self._q(row)[0], zu, z3
        j = int(idx) if idx.isdigit() else -1
        if not 0 <= j < self.m:
            raise ArgumentError(f"unknown signal {name!r}", field="signal")
        mr = self.mount_rows[j : j + 1]
        ur = self.unsprung_rows[j : j + 1]
        if base == "force":
            if self.actuator.ideal:
                d = np.zeros(self.m)
                d[j] = 1.0
                return np.zeros(self.states), d, z3
            c = np.zeros(self.states)
            c[2 * n + j] = 1.0
            return c, zu, z3
        if base == "stroke":
            return self._q(mr)[0], zu, z3
        if base == "rel_vel":
            return self._v(mr)[0], zu, z3
        if base == "platform_vel":
            return self._v(mr + ur)[0], zu, np.array([0.0, self.unsprung_direct[j], 0.0])
        if base == "platform_acc":
            c, d, e = self._acc(mr + ur)
            return c[0], d[0], e[0] + np.array([0.0, 0.0, self.unsprung_direct[j]])
        raise ArgumentError(f"unknown signal {name!r}", field="signal")

    def acceleration_rows(self, names) -> np.ndarray:
        """Rows of signals on the free-DOF accelerations ``q''`` (zero for signals that are
        not accelerations): what a nonlinear acceleration adds to their linear value.

        Args:
            names: Signal names (:meth:`signal`).
        """
        out = np.zeros((len(names), self.n))
        for i, name in enumerate(names):
            base, _, idx = name.partition(":")
            if name == "tool_acc":
                out[i] = self.lin.output_map(["ee_z"])[0][0]
            elif name == "sprung_com_acc":
                lin = self.lin
                i_s = lin.dof_names.index("z_s")
                free = [lin.dof_names.index(f) for f in lin.free_names]
                out[i] = lin.M_full[i_s, free] / lin.M_full[i_s, i_s]
            elif base == "platform_acc":
                j = int(idx)
                out[i] = self.mount_rows[j] + self.unsprung_rows[j]
        return out

    def signals(self, names) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Several signals stacked: ``(C, D_u, E_xi)``.

        Args:
            names: Signal names.
        """
        parts = [self.signal(nm) for nm in names]
        return tuple(np.array([p[i] for p in parts]).reshape(len(parts), -1) for i in range(3))

    def sensor_names(self) -> tuple[str, ...]:
        """The measured signals: platform accelerometers and deflections at each mount,
        the joint encoders and (if the actuator table gives its noise) the tool accelerometer."""
        names = [f"platform_acc:{j}" for j in range(self.m)]
        names += [f"stroke:{j}" for j in range(self.m)]
        names += [f"joint:{nm}" for nm in self.lin.spec.joint_names]
        if self.actuator.tool_accelerometer_noise is not None:
            names.append("tool_acc")
        return tuple(names)

    def sensor_noise(self) -> np.ndarray:
        """One-sided noise densities of :meth:`sensor_names` [unit/sqrt(Hz)]."""
        act = self.actuator
        out = [act.accelerometer_noise] * self.m + [act.deflection_noise] * self.m
        out += [act.encoder_noise] * len(self.lin.spec.joint_names)
        if act.tool_accelerometer_noise is not None:
            out.append(act.tool_accelerometer_noise)
        return np.array(out, dtype=float)

    def shaped(self, psd, band_hz=DEFAULT_BAND_HZ) -> ShapedPlant:
        """This plant driven by the white ground velocity of an ISO 8608 floor (band W).

        Args:
            psd: The floor (an ISO 8608 class at a speed).
            band_hz: ``(f_lo, f_hi)`` of the band filter [Hz].
        """
        ag, bg, eg = floor_filter(band_hz)
        ns, k = self.states, 4
        a = np.zeros((ns + k, ns + k))
        a[:ns, :ns] = self.A
        a[:ns, ns:] = self.B_xi @ eg
        a[ns:, ns:] = ag
        b_u = np.vstack([self.B_u, np.zeros((k, self.m))])
        b_w = np.vstack([np.zeros((ns, 1)), bg])
        return ShapedPlant(self, a, b_u, b_w, eg, velocity_psd(psd), tuple(band_hz))


@dataclass(frozen=True, eq=False)
class ShapedPlant:
    """The plant with the floor's shaping filter: ``Z = (X, g)``, ``Z' = A Z + B_u u + B_w w``.

    Attributes:
        core: The :class:`ActivePlant`.
        A: State matrix over ``Z``.
        B_u: Command input matrix.
        B_w: White ground-velocity input.
        E: ``(x, x', x'')`` on the filter states.
        velocity_psd: One-sided PSD of ``w`` [m^2/s^2/Hz] (two-sided intensity half of it).
        band_hz: The band of W.
    """

    core: ActivePlant
    A: np.ndarray
    B_u: np.ndarray
    B_w: np.ndarray
    E: np.ndarray
    velocity_psd: float
    band_hz: tuple[float, float]

    def signals(self, names) -> tuple[np.ndarray, np.ndarray]:
        """Signals as ``(C on Z, D on u)``.

        Args:
            names: Signal names.
        """
        c, d, e = self.core.signals(names)
        return np.hstack([c, e @ self.E]), d


def _mount_geometry(lin: LinearModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Deflection rows per mount, absolute unsprung rows and their ground terms.

    Heave: one mount, deflection ``z_s``, unsprung ``z_u`` (or the ground). Rocking: mount
    j at ``(x_j, y_j)`` deflects by ``T_j (z_s, pitch_s, roll_s)`` and its unsprung point
    moves by ``T_j (z_u, pitch_u, roll_u)`` (prescribed ones follow the in-phase ground).
    """
    from platvib.model import platform as plat

    if lin.spec.platform.rocking:
        points, _ = plat.mount_table(lin.spec.isolator)
        t = plat.plane_rows(points)
        sprung, unsprung = ("z_s", "pitch_s", "roll_s"), ("z_u", "pitch_u", "roll_u")
    else:
        t = np.ones((1, 1))
        sprung, unsprung = ("z_s",), ("z_u",)
    rows_s, _ = lin.output_map(list(sprung))
    rows_u, direct_u = lin.output_map(list(unsprung))
    return t @ rows_s, t @ rows_u, t @ direct_u
