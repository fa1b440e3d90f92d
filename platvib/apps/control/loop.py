"""Controllers as linear systems on named signals, the closed loop and its H2 figures.

A controller reads signals ``y`` (sensors, with their noise, or ideal signals) and
commands the actuators: ``xc' = A xc + B y``, ``u = C xc + D y``. The closed loop of a
plant (:class:`~platvib.apps.control.plant.ActivePlant` on the ground ``xi = (x, x', x'')``,
or :class:`~platvib.apps.control.plant.ShapedPlant` on the white ground velocity ``w``)
is one state-space system with the exogenous inputs and the sensor noise. RMS figures
on the floor are H2 norms: ``A P + P A^T + B Q B^T = 0`` with the two-sided intensities
``Q = diag(S_v / 2, sigma_i^2 / 2)``, ``var(z) = C P C^T``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from platvib.errors import ArgumentError

__all__ = [
    "METRICS",
    "ClosedLoop",
    "Controller",
    "DiscreteController",
    "close_loop",
    "h2_covariance",
    "h2_rms",
    "is_stable",
    "passive_controller",
]

#: Figures of a closed loop on the floor: name -> signal (per actuator for force/stroke).
METRICS = {
    "tool_rms_m": "tool",
    "tool_acc_rms_m_s2": "tool_acc",
    "force_rms_n": "force",
    "stroke_rms_m": "stroke",
}


@dataclass(frozen=True, eq=False)
class Controller:
    """A linear controller ``xc' = A xc + B y``, ``u = C xc + D y``.

    Attributes:
        name: ``passive``, ``skyhook``, ``lqr`` ...
        inputs: The signals it reads (see :meth:`ActivePlant.signal`).
        noise: One-sided noise density of each input [unit/sqrt(Hz)] (0: ideal signal).
        A: Controller state matrix (``0 x 0`` for a static law).
        B: ``states x inputs``.
        C: ``m x states``.
        D: ``m x inputs``.
        info: Design figures (weights, gains) for reports.
    """

    name: str
    inputs: tuple[str, ...]
    noise: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        k = self.A.shape[0]
        p = len(self.inputs)
        if self.B.shape != (k, p) or self.C.shape[1] != k or self.D.shape != (self.C.shape[0], p):
            raise ArgumentError("inconsistent controller matrices", field="controller")
        if self.noise.shape != (p,):
            raise ArgumentError("one noise density per input", field="controller")

    @property
    def m(self) -> int:
        """Commands (actuators)."""
        return self.C.shape[0]

    def blended(self, other: Controller, weight: float) -> Controller:
        """Matrices interpolated ``(1 - weight) self + weight other`` (same structure).

        Args:
            other: A controller of the same structure.
            weight: Share of ``other``, 0-1.
        """
        if self.inputs != other.inputs or self.A.shape != other.A.shape:
            raise ArgumentError("controllers of different structure", field="controller")
        mix = {
            k: (1.0 - weight) * getattr(self, k) + weight * getattr(other, k)
            for k in ("A", "B", "C", "D")
        }
        return Controller(self.name, self.inputs, self.noise, info=dict(self.info), **mix)


@dataclass(frozen=True, eq=False)
class DiscreteController:
    """A controller designed in discrete time: ``xc+ = A xc + B y + E u_applied``,
    ``u = C xc + D y`` with ``(A, B, C, D)`` the matrices of ``law``, run at the interval
    ``sample_s`` (it has no continuous figures). ``E`` feeds the applied (saturated) command
    back to the controller's state (an observer that knows what the actuator got: no
    wind-up); without saturation the controller is ``(A + E C, B + E D, C, D)``.

    Attributes:
        law: The matrices, inputs, noise and info (a :class:`Controller` read as discrete).
        sample_s: Sample interval [s].
        E: ``states x m``, the applied command into the state.
    """

    law: Controller
    sample_s: float
    E: np.ndarray

    def __getattr__(self, key: str):
        if key in ("name", "inputs", "noise", "A", "B", "C", "D", "info", "m"):
            return getattr(self.law, key)
        raise AttributeError(key)


def passive_controller(m: int) -> Controller:
    """No command: the isolator alone.

    Args:
        m: Number of actuators.
    """
    return Controller(
        "passive", (), np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((m, 0)),
        np.zeros((m, 0)),
    )  # fmt: skip


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """``s' = A s + B d``, ``z = C s + D d`` with ``d = (exogenous, noise)``.

    Attributes:
        A: Closed-loop state matrix (plant states, then controller states).
        B: Inputs: the exogenous ones, then one per controller input's noise.
        exogenous: Number of exogenous inputs (``w`` or ``xi``).
        noise: One-sided densities of the noise inputs.
        rows: Builder of output rows: ``rows(names) -> (C, D)``.
    """

    A: np.ndarray
    B: np.ndarray
    exogenous: int
    noise: np.ndarray
    rows: object

    def poles(self) -> np.ndarray:
        """Closed-loop eigenvalues [1/s]."""
        return np.linalg.eigvals(self.A)


def is_stable(loop: ClosedLoop, margin: float = 1e-9) -> bool:
    """True when every closed-loop pole has ``Re < -margin`` [1/s].

    Args:
        loop: The closed loop.
        margin: Least decay rate counted as stable [1/s].
    """
    return bool(np.all(loop.poles().real < -margin))


def close_loop(a, b_u, b_d, signals, ctrl: Controller) -> ClosedLoop:
    """The closed loop of a plant ``X' = a X + b_u u + b_d d`` and a controller.

    A rewrite of python-control's ``feedback(P, K, sign=+1)`` (the same A and B to
    rounding: ``tests/test_control_discretisation.py``), kept for a missing feature and a
    measured gain: ``rows(names)`` maps any plant signal onto the loop's state afterwards
    (python-control needs every output named before the loop is closed), and on the paper
    model's LQG (19 + 19 states) it took 1.0 ms against 3.5 ms for building the two
    ``StateSpace`` objects and ``feedback`` (3.5x), paid per configuration of a workspace.

    Args:
        a: Plant state matrix.
        b_u: Command input matrix (``states x m``).
        b_d: Exogenous input matrix.
        signals: ``names -> (C on X, D on u, E on d)``: the plant's signal rows.
        ctrl: The controller.

    Returns:
        The closed loop; its ``rows(names)`` gives any plant signal on the loop's state
        and inputs.
    """
    ns, m = a.shape[0], b_u.shape[1]
    k, p, nd = ctrl.A.shape[0], len(ctrl.inputs), b_d.shape[1]
    cy, dy, ey = signals(ctrl.inputs) if p else (np.zeros((0, ns)), np.zeros((0, m)), None)
    ey = np.zeros((p, nd)) if ey is None else ey
    f = np.linalg.inv(np.eye(m) - ctrl.D @ dy)
    # u = ku_x X + ku_c xc + ku_d d + ku_n nu
    ku_x = f @ ctrl.D @ cy
    ku_c = f @ ctrl.C
    ku_d = f @ ctrl.D @ ey
    ku_n = f @ ctrl.D
    ku = np.hstack([ku_x, ku_c])  # on the loop state
    kd = np.hstack([ku_d, ku_n])  # on the loop inputs
    big_a = np.zeros((ns + k, ns + k))
    big_b = np.zeros((ns + k, nd + p))
    big_a[:ns] = np.hstack([a, np.zeros((ns, k))]) + b_u @ ku
    big_b[:ns] = np.hstack([b_d, np.zeros((ns, p))]) + b_u @ kd
    if k:
        y_s = np.hstack([cy, np.zeros((p, k))]) + dy @ ku  # y on the loop state
        y_d = np.hstack([ey, np.eye(p)]) + dy @ kd  # y on the loop inputs
        big_a[ns:] = ctrl.B @ y_s
        big_a[ns:, ns:] += ctrl.A
        big_b[ns:] = ctrl.B @ y_d

    def rows(names):
        c, d, e = signals(names)
        c_loop = np.hstack([c, np.zeros((len(names), k))]) + d @ ku
        d_loop = np.hstack([e, np.zeros((len(names), p))]) + d @ kd
        return c_loop, d_loop

    return ClosedLoop(big_a, big_b, nd, np.asarray(ctrl.noise, dtype=float), rows)


def h2_covariance(loop: ClosedLoop, names, velocity_psd: float) -> np.ndarray:
    """Covariance of signals of a closed loop on a white ground velocity (Lyapunov).

    Args:
        loop: A closed loop whose single exogenous input is the ground velocity ``w``.
        names: Signal names (none with a direct term in a white input).
        velocity_psd: One-sided PSD of ``w`` [m^2/s^2/Hz].

    Raises:
        ArgumentError: the loop is not stable (no stationary RMS).
    """
    c, _, p = _lyapunov(loop, names, velocity_psd)
    return c @ p @ c.T


def _lyapunov(loop: ClosedLoop, names, velocity_psd: float):
    """``(C scaled, D, P)``: the signals' rows on the balanced state and its covariance."""
    from scipy.linalg import matrix_balance, solve_continuous_lyapunov

    if loop.exogenous != 1:
        raise ArgumentError("the H2 figures need the shaped plant (one input w)", field="plant")
    if not is_stable(loop):
        raise ArgumentError("the closed loop is unstable: no stationary RMS", field="controller")
    q = np.concatenate([[velocity_psd / 2.0], loop.noise**2 / 2.0])
    # balance first (D^-1 A D): the states span N to um and Hz to kHz, and Bartels-Stewart
    # on the raw matrices loses ~1e-4 of the variance (measured against the frequency integral)
    scale = matrix_balance(loop.A, permute=False, separate=True)[1][0]
    a = loop.A * scale[None, :] / scale[:, None]
    b = loop.B / scale[:, None]
    p = solve_continuous_lyapunov(a, -(b * q[None, :]) @ b.T)
    c, d = loop.rows(list(names))
    return c * scale[None, :], d * (q[None, :] > 0), p


def h2_rms(loop: ClosedLoop, names, velocity_psd: float) -> np.ndarray:
    """RMS of signals of a closed loop on a white ground velocity (H2 norm, Lyapunov).

    Args:
        loop: A closed loop whose single exogenous input is the ground velocity ``w``.
        names: Signal names.
        velocity_psd: One-sided PSD of ``w`` [m^2/s^2/Hz].

    Returns:
        RMS per signal; ``inf`` where a signal has a direct term in a white input.

    Raises:
        ArgumentError: the loop is not stable (no stationary RMS).
    """
    c, d, p = _lyapunov(loop, names, velocity_psd)
    var = np.einsum("ij,jk,ik->i", c, p, c)
    direct = np.any(np.abs(d) > 0, axis=1)
    out = np.sqrt(np.maximum(var, 0.0))
    out[direct] = np.inf
    return out
