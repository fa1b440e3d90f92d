"""The impedance EKF: exact one-step map of the motion, its Jacobian, two filters."""

from __future__ import annotations

import math

import numpy as np

# ---------------------------------------------------------------------------- discretisation
# Augmented state w = (y, v, dy/da, dv/da, dy/dc, dv/dc, dy/dg, dv/dg, f, f') with
# (a, c, g) = (-k/m, -b/m, 1/m) held over the step and f linear in time.
_I5 = np.eye(5)
_ONES = (np.array([0, 2, 3, 4, 5, 6, 7, 8]), np.array([1, 3, 0, 5, 1, 7, 8, 9]))
_A_AT = (np.array([1, 3, 5, 7]), np.array([0, 2, 4, 6]))
_C_AT = (np.array([1, 3, 5, 7]), np.array([1, 3, 5, 7]))
_TAYLOR_ORDER = 8
_THETA_MAX = 0.25  # scaled step norm of the Taylor series (truncation ~ 0.25^9/9! ~ 1e-11)


class _Propagator:
    """Exact one-step map of the motion (parameters held, force linear) and its Jacobian."""

    def __init__(self):
        self._x = np.zeros((10, 10))
        self._u = np.zeros((10, 10))
        self._w0 = np.zeros(10)

    def __call__(self, x: np.ndarray, f0: float, f1: float, dtau: float):
        """Propagate state ``x`` (5,) over ``dtau`` with force ``f0 -> f1``.

        Returns:
            ``(x_next, F)``: the new state (5,) and the 5 x 5 Jacobian of the map at ``x``.
        """
        a, c, g = float(x[2]), float(x[3]), float(x[4])
        rho = dtau * max(1.0, math.sqrt(abs(a)), abs(c), abs(g))
        if not rho <= 1e6:  # non-finite or exploded state: divergence, reported downstream
            return np.full(5, np.nan), np.full((5, 5), np.nan)
        s = 0 if rho <= _THETA_MAX else math.ceil(math.log2(rho / _THETA_MAX))
        h = dtau / (1 << s)
        X = self._x
        X[_ONES] = h
        X[_A_AT] = a * h
        X[_C_AT] = c * h
        X[1, 8] = g * h
        # order of the Taylor series: truncation rho^(p+1)/(p+1)! below 1e-13
        rho_s = rho / (1 << s)
        order = _TAYLOR_ORDER
        while order > 3 and rho_s**order / math.factorial(order) < 1e-13:
            order -= 1
        T = X * (1.0 / order)
        T.flat[::11] += 1.0
        U = self._u
        for k in range(order - 1, 0, -1):
            np.matmul(X, T, out=U)
            U *= 1.0 / k
            U.flat[::11] += 1.0
            T, U = U, T
        for _ in range(s):
            np.matmul(T, T, out=U)
            T, U = U, T
        w0 = self._w0
        w0[0] = x[0]
        w0[1] = x[1]
        w0[8] = f0
        w0[9] = (f1 - f0) / dtau
        w = T @ w0
        xn = x.copy()
        xn[0] = w[0]
        xn[1] = w[1]
        F = _I5.copy()
        F[0:2, 0:2] = T[0:2, 0:2]
        F[0:2, 2:5] = w[2:8].reshape(3, 2).T
        return xn, F


def _process_noise(x: np.ndarray, dtau: float, dt: float, q_drift: float, q_force: float):
    """Process noise of one step (dimensionless): parameter random walk + force noise."""
    Q = np.zeros((5, 5))
    Q[2, 2] = Q[3, 3] = Q[4, 4] = q_drift * dt
    if q_force > 0.0:
        q = q_force * float(x[4]) ** 2
        Q[0, 0] = q * dtau**4 / 4.0
        Q[0, 1] = Q[1, 0] = q * dtau**3 / 2.0
        Q[1, 1] = q * dtau**2
    return Q


_H = np.array([[1.0, 0.0, 0.0, 0.0, 0.0]])


def _hjacobian(x):
    return _H


def _hx(x):
    return x[0:1]


# ---------------------------------------------------------------------------- the two EKFs
class LeanEKF:
    """The impedance EKF without filterpy's per-step bookkeeping (same equations).

    Works in whatever consistent units it is given (the observer feeds dimensionless ones).

    Args:
        x0: Initial state ``(y, y', -k/m, -b/m, 1/m)``.
        P0: Initial covariance (5 x 5).
        r: Measurement noise variance of ``y``.
        q_drift: Random-walk intensity of the parameter states [per unit of ``dt``].
        q_force: Variance of the force noise (drives the motion states).
    """

    def __init__(self, x0, P0, r: float, q_drift: float = 0.0, q_force: float = 0.0):
        self.x = np.array(x0, dtype=float).reshape(5)
        self.P = np.array(P0, dtype=float).reshape(5, 5)
        self.r = float(r)
        self.q_drift = float(q_drift)
        self.q_force = float(q_force)
        self._prop = _Propagator()

    def predict(self, f0: float, f1: float, dtau: float, dt: float) -> None:
        """Propagate over one step.

        Args:
            f0: Force at the start of the step (scaled).
            f1: Force at its end (scaled).
            dtau: Step in the filter's time unit.
            dt: Step [s] (the random walk's time).
        """
        Q = _process_noise(self.x, dtau, dt, self.q_drift, self.q_force)
        self.x, F = self._prop(self.x, f0, f1, dtau)
        self.P = F @ self.P @ F.T + Q

    def update(self, z: float) -> tuple[float, float]:
        """Measurement update; returns ``(innovation, S)``.

        Args:
            z: Measured position (scaled).
        """
        P = self.P
        p = P[:, 0].copy()
        S = p[0] + self.r
        nu = z - self.x[0]
        self.x = self.x + p * (nu / S)
        P = P - p[:, None] * (p * (1.0 / S))
        self.P = 0.5 * (P + P.T)
        return nu, S

    def step(self, f0: float, f1: float, dtau: float, dt: float, z: float) -> tuple[float, float]:
        """Predict then update; returns ``(innovation, S)``.

        Args:
            f0: Force at the start of the step (scaled).
            f1: Force at its end (scaled).
            dtau: Step in the filter's time unit.
            dt: Step [s].
            z: Measured position (scaled).
        """
        self.predict(f0, f1, dtau, dt)
        return self.update(z)


def _filterpy_class():
    from filterpy.kalman import ExtendedKalmanFilter

    class _ImpedanceEKF(ExtendedKalmanFilter):
        """filterpy's EKF with the impedance model: ``predict_x`` overridden, F set per step."""

        def __init__(self, x0, P0, r: float, q_drift: float = 0.0, q_force: float = 0.0):
            super().__init__(dim_x=5, dim_z=1)
            self.x = np.array(x0, dtype=float).reshape(5, 1)
            self.P = np.array(P0, dtype=float).reshape(5, 5)
            self.R = np.array([[float(r)]])
            self.q_drift = float(q_drift)
            self.q_force = float(q_force)
            self._prop = _Propagator()

        def predict_x(self, u=0):
            f0, f1, dtau = u
            x, self.F = self._prop(self.x.reshape(5), f0, f1, dtau)
            self.x = x.reshape(5, 1)

        def step(self, f0, f1, dtau, dt, z):
            """Predict then update; returns ``(innovation, S)``."""
            self.Q = _process_noise(self.x.reshape(5), dtau, dt, self.q_drift, self.q_force)
            self.predict(u=(f0, f1, dtau))
            self.update(np.array([z]), _hjacobian, _hx)
            return float(self.y[0, 0]), float(self.S[0, 0])

    return _ImpedanceEKF


def ImpedanceEKF(x0, P0, r: float, q_drift: float = 0.0, q_force: float = 0.0):
    """The impedance EKF as a subclass of ``filterpy.kalman.ExtendedKalmanFilter``.

    Same ``step`` as :class:`LeanEKF`; ``x`` is a 5 x 1 column (filterpy's convention).
    filterpy is imported only when this is called.

    Args:
        x0: Initial state ``(y, y', -k/m, -b/m, 1/m)``.
        P0: Initial covariance (5 x 5).
        r: Measurement noise variance of ``y``.
        q_drift: Random-walk intensity of the parameter states.
        q_force: Variance of the force noise.
    """
    return _filterpy_class()(x0, P0, r, q_drift, q_force)


__all__ = ["EKF_HOLDS", "ImpedanceEKF", "LeanEKF", "force_ramps", "moment_ramp", "reset_motion"]


#: Intersample models of the force the EKF takes.
EKF_HOLDS = ("band-limited", "zoh", "foh")
_GAP = 3.0  # a step this many times the previous one (or the typical one) is a gap


def force_ramps(t, f, hold: str):
    """The force ramp ``(f_a, f_b)`` over every sample interval ``[t_i-1, t_i]``.

    ``"foh"``: the samples themselves (linear between samples). ``"zoh"``: ``f_i-1`` held
    (a DAC; exact). ``"band-limited"``: the ramp with the same first two moments
    (``int p``, ``int u p`` over the interval) as the quadratic through ``f_i-2, f_i-1, f_i``
    (a smooth force between its samples, no look-ahead, so the streaming observer does the
    same); at the first interval and after a gap, the linear ramp.

    Args:
        t: Sample times [s].
        f: Force samples [N].
        hold: One of :data:`EKF_HOLDS`.

    Returns:
        Arrays ``f_a, f_b`` of length ``len(t)`` (index 0 unused).
    """
    f = np.asarray(f, dtype=float)
    fa = np.empty_like(f)
    fb = np.empty_like(f)
    fa[1:] = f[:-1]
    fb[1:] = f[1:] if hold != "zoh" else f[:-1]
    fa[0] = fb[0] = f[0]
    if hold != "band-limited" or f.size < 3:
        return fa, fb
    dt = np.diff(np.asarray(t, dtype=float))
    r = dt[:-1] / dt[1:]
    ok = (r < _GAP) & (r > 1.0 / _GAP)
    a, b = moment_ramp(f[:-2], f[1:-1], f[2:], r)
    fa[2:] = np.where(ok, a, fa[2:])
    fb[2:] = np.where(ok, b, fb[2:])
    return fa, fb


def moment_ramp(f2, f1, f0, r):
    """The ramp ``(a, b)`` over ``[t_1, t_0]`` with the moments of the quadratic through
    ``f2, f1, f0`` at ``t_1 - r (t_0 - t_1), t_1, t_0`` (scalars or arrays).

    Args:
        f2: Force two samples back [N].
        f1: Force at the start of the interval [N].
        f0: Force at its end [N].
        r: Previous interval over this one.
    """
    c2 = (f2 - f1 + r * (f0 - f1)) / (r * (1.0 + r))
    c1 = f0 - f1 - c2
    m0 = f1 + c1 / 2 + c2 / 3
    m1 = f1 / 2 + c1 / 3 + c2 / 4
    return 4 * m0 - 6 * m1, 6 * m1 - 2 * m0


def reset_motion(P: np.ndarray, var_y: float = 1.0, var_v: float = 1.0) -> np.ndarray:
    """Covariance after a gap: the motion states ``(y, y')`` forgotten (their correlations
    with the parameters dropped, large variances), the parameters' block kept.

    Args:
        P: The covariance (5 x 5).
        var_y: New variance of the position state.
        var_v: New variance of the velocity state.
    """
    P = np.array(P, dtype=float)
    P[0:2, :] = 0.0
    P[:, 0:2] = 0.0
    P[0, 0] = var_y
    P[1, 1] = var_v
    return P
