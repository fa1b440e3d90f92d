"""The impedance EKF: exact one-step map of the motion, its Jacobian, two filters."""

from __future__ import annotations

import functools
import math

import numpy as np

# ---------------------------------------------------------------------------- discretisation
# Augmented state w = (y, v, dy/da, dv/da, dy/dc, dv/dc, dy/dg, dv/dg, f and its first three
# time derivatives) with (a, c, g) = (-k/m, -b/m, 1/m) held over the step and f a cubic in time.
_I5 = np.eye(5)
_ONES = (np.array([0, 2, 3, 4, 5, 6, 7, 8, 9, 10]), np.array([1, 3, 0, 5, 1, 7, 8, 9, 10, 11]))
_NW = 12
_A_AT = (np.array([1, 3, 5, 7]), np.array([0, 2, 4, 6]))
_C_AT = (np.array([1, 3, 5, 7]), np.array([1, 3, 5, 7]))
_TAYLOR_ORDER = 8
_THETA_MAX = 0.25  # scaled step norm of the Taylor series (truncation ~ 0.25^9/9! ~ 1e-11)


class _Propagator:
    """Exact one-step map of the motion (parameters held, force a cubic) and its Jacobian."""

    def __init__(self):
        self._x = np.zeros((_NW, _NW))
        self._u = np.zeros((_NW, _NW))
        self._w0 = np.zeros(_NW)

    def __call__(
        self, x: np.ndarray, f0: float, f1: float, dtau: float, e2: float = 0.0, e3: float = 0.0
    ):
        """Propagate state ``x`` (5,) over ``dtau`` with the force
        ``p(u) = f0 + (f1 - f0) u + e2 (u^2 - u) + e3 (u^3 - u)``, ``u`` from 0 to 1.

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
        # order of the Taylor series: truncation rho^(p+1)/(p+1)! below 1e-13, at least 5 (the
        # chain from the third derivative of the force to the position is 5 long: exact)
        rho_s = rho / (1 << s)
        order = _TAYLOR_ORDER
        while order > 5 and rho_s**order / math.factorial(order) < 1e-13:
            order -= 1
        T = X * (1.0 / order)
        T.flat[:: _NW + 1] += 1.0
        U = self._u
        for k in range(order - 1, 0, -1):
            np.matmul(X, T, out=U)
            U *= 1.0 / k
            U.flat[:: _NW + 1] += 1.0
            T, U = U, T
        for _ in range(s):
            np.matmul(T, T, out=U)
            T, U = U, T
        w0 = self._w0
        w0[0] = x[0]
        w0[1] = x[1]
        w0[8] = f0
        w0[9] = (f1 - f0 - e2 - e3) / dtau
        w0[10] = 2.0 * e2 / dtau**2
        w0[11] = 6.0 * e3 / dtau**3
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

    A rewrite of filterpy's ``ExtendedKalmanFilter`` (:func:`ImpedanceEKF`, the reference a
    test holds it to, 1e-9), kept for a measured gain that the streaming target needs: on
    the same 5000-sample record in one run, 12 700 steps/s against filterpy's 7 700 (1.66x
    CPU, 1.79x wall; the shared propagator is 61 us of its 79 us per step, filterpy's copies
    and checks add 52 us), and only the lean one meets the 10 000 samples/s per filter of
    ``scripts/bench_estimation.py``. Both share :class:`_Propagator` (the one home of the
    motion's discretisation) and :func:`_process_noise`.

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

    def predict(
        self, f0: float, f1: float, dtau: float, dt: float, e2: float = 0.0, e3: float = 0.0
    ) -> None:
        """Propagate over one step.

        Args:
            f0: Force at the start of the step (scaled).
            f1: Force at its end (scaled).
            dtau: Step in the filter's time unit.
            dt: Step [s] (the random walk's time).
            e2: Quadratic term of the force over the step (:class:`_Propagator`).
            e3: Cubic term.
        """
        Q = _process_noise(self.x, dtau, dt, self.q_drift, self.q_force)
        self.x, F = self._prop(self.x, f0, f1, dtau, e2, e3)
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

    def step(
        self,
        f0: float,
        f1: float,
        dtau: float,
        dt: float,
        z: float,
        e2: float = 0.0,
        e3: float = 0.0,
    ) -> tuple[float, float]:
        """Predict then update; returns ``(innovation, S)``.

        Args:
            f0: Force at the start of the step (scaled).
            f1: Force at its end (scaled).
            dtau: Step in the filter's time unit.
            dt: Step [s].
            z: Measured position (scaled).
            e2: Quadratic term of the force over the step (:class:`_Propagator`).
            e3: Cubic term.
        """
        self.predict(f0, f1, dtau, dt, e2, e3)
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
            x, self.F = self._prop(self.x.reshape(5), *u)
            self.x = x.reshape(5, 1)

        def step(self, f0, f1, dtau, dt, z, e2=0.0, e3=0.0):
            """Predict then update; returns ``(innovation, S)``."""
            self.Q = _process_noise(self.x.reshape(5), dtau, dt, self.q_drift, self.q_force)
            self.predict(u=(f0, f1, dtau, e2, e3))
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


__all__ = [
    "ChangeDetector",
    "EKF_HOLDS",
    "ImpedanceEKF",
    "LeanEKF",
    "HALF_WIDTH",
    "cubic_terms",
    "force_pieces",
    "reconstruction_weights",
    "reopen_parameters",
    "reset_motion",
]


#: Intersample models of the force the EKF takes.
EKF_HOLDS = ("band-limited", "zoh", "foh")
_GAP = 3.0  # a step this many times the previous one (or the typical one) is a gap


#: Samples on either side of an interval the band-limited reconstruction uses (the look-ahead
#: of the streaming observer is one less: ``t_i+1 .. t_i+15`` for the interval ending at ``t_i``).
HALF_WIDTH = 16
_BAND = 0.4  # fraction of the sample rate up to which the reconstruction is designed
_EXACT_DEGREE = 7  # polynomials up to this degree are reconstructed exactly
_UNIFORM = 1e-3  # relative spread of the steps of a window taken as uniform (0.1 %)


@functools.cache
def reconstruction_weights() -> np.ndarray:
    """The ``(4, 2 HALF_WIDTH)`` map from the samples ``f_-15 .. f_16`` (``f_0, f_1`` at the
    ends of an interval) to the cubic ``c0 + c1 u + c2 u^2 + c3 u^3`` (``u`` from 0 to 1) with
    the same first four moments ``int u^j f du`` as the band-limited force.

    Designed by least squares over sinusoids from 0 to 0.4 of the sample rate, constrained to
    be exact for polynomials up to degree 7: the moments are within 1e-6 of the force's up to
    0.05 of the sample rate, 8e-6 up to 0.35 and 4e-5 at 0.4 (the 4-point cubic is off by
    7.5 % at 0.25 and 35 % at 0.4). The exact map of the motion over the step then takes the
    force's effect to that accuracy.
    """
    xg, wg = np.polynomial.legendre.leggauss(32)
    ug, wu = 0.5 * (xg + 1.0), 0.5 * wg
    m = np.arange(1 - HALF_WIDTH, HALF_WIDTH + 1, dtype=float)
    w = 2 * math.pi * np.linspace(0.0, _BAND, 600)
    E = np.exp(1j * np.outer(w, m))
    mom = (np.exp(1j * np.outer(w, ug)) * wu) @ (ug[:, None] ** np.arange(4))
    A = np.concatenate([E.real, E.imag])
    B = np.concatenate([mom.real, mom.imag])
    C = np.array([m**q for q in range(_EXACT_DEGREE + 1)])
    D = np.array([[1.0 / (j + q + 1) for j in range(4)] for q in range(_EXACT_DEGREE + 1)])
    nc = C.shape[0]
    kkt = np.block([[A.T @ A, C.T], [C, np.zeros((nc, nc))]])
    sol = np.linalg.solve(kkt, np.vstack([A.T @ B, D]))[: m.size]  # samples -> moments
    hilbert = np.array([[1.0 / (i + j + 1) for j in range(4)] for i in range(4)])
    return np.linalg.solve(hilbert, sol.T)


def _pieces_from_cubic(c):
    """``(fa, fb, e2, e3)`` of the cubic ``c0 + c1 u + c2 u^2 + c3 u^3`` (last axis of ``c``).

    Args:
        c: Monomial coefficients, shape (..., 4).
    """
    c = np.asarray(c)
    return c[..., 0], c[..., 0] + c[..., 1] + c[..., 2] + c[..., 3], c[..., 2], c[..., 3]


def force_pieces(t, f, hold: str):
    """The force over every sample interval ``[t_i-1, t_i]`` as
    ``p(u) = fa + (fb - fa) u + e2 (u^2 - u) + e3 (u^3 - u)``, ``u`` from 0 to 1.

    ``"foh"``: the samples themselves (linear between samples). ``"zoh"``: ``f_i-1`` held
    (a DAC; exact). ``"band-limited"``: the cubic with the moments of the band-limited force
    (:func:`reconstruction_weights`, from the ``2 HALF_WIDTH`` samples around the interval:
    a look-ahead the streaming observer waits for); where those samples are not uniformly
    spaced (the record's ends, gaps, irregular steps) the cubic through ``f_i-2 .. f_i+1``
    (:func:`cubic_terms`; the quadratic at the very ends and next to a gap).

    Args:
        t: Sample times [s].
        f: Force samples [N].
        hold: One of :data:`EKF_HOLDS`.

    Returns:
        Arrays ``fa, fb, e2, e3`` of length ``len(t)`` (index 0 unused).
    """
    f = np.asarray(f, dtype=float)
    fa = np.empty_like(f)
    fb = np.empty_like(f)
    fa[1:] = f[:-1]
    fb[1:] = f[1:] if hold != "zoh" else f[:-1]
    fa[0] = fb[0] = f[0]
    e2 = np.zeros_like(f)
    e3 = np.zeros_like(f)
    if hold != "band-limited" or f.size < 3:
        return fa, fb, e2, e3
    dt = np.diff(np.asarray(t, dtype=float))
    n = f.size
    rp = np.ones(n)  # previous interval over this one (interval i ends at sample i)
    rn = np.ones(n)  # next interval over this one
    rp[2:] = dt[:-1] / dt[1:]
    rn[1:-1] = dt[1:] / dt[:-1]
    has_p = np.zeros(n, dtype=bool)
    has_n = np.zeros(n, dtype=bool)
    has_p[2:] = (rp[2:] < _GAP) & (rp[2:] > 1.0 / _GAP)
    has_n[1:-1] = (rn[1:-1] < _GAP) & (rn[1:-1] > 1.0 / _GAP)
    fm = np.zeros(n)
    fp = np.zeros(n)
    fm[2:] = f[:-2]
    fp[1:-1] = f[2:]
    e2[1:], e3[1:] = cubic_terms(
        fm[1:], fa[1:], fb[1:], fp[1:], rp[1:], rn[1:], has_p[1:], has_n[1:]
    )
    L = 2 * HALF_WIDTH
    if n >= L:  # interval i (HALF_WIDTH .. n - HALF_WIDTH) from f_i-16 .. f_i+15
        win_dt = np.lib.stride_tricks.sliding_window_view(dt, L - 1)
        uniform = np.ptp(win_dt, axis=1) <= _UNIFORM * win_dt[:, 0]
        c = np.lib.stride_tricks.sliding_window_view(f, L) @ reconstruction_weights().T
        a, b, q2, q3 = _pieces_from_cubic(c)
        sl = slice(HALF_WIDTH, n - HALF_WIDTH + 1)
        fa[sl] = np.where(uniform, a, fa[sl])
        fb[sl] = np.where(uniform, b, fb[sl])
        e2[sl] = np.where(uniform, q2, e2[sl])
        e3[sl] = np.where(uniform, q3, e3[sl])
    return fa, fb, e2, e3


def cubic_terms(fm, f0, f1, fp, rp, rn, has_p=True, has_n=True):
    """``(e2, e3)`` of the interpolating polynomial over ``[t_0, t_1]`` (scalars or arrays).

    The cubic through ``fm, f0, f1, fp`` at ``u = -rp, 0, 1, 1 + rn`` (``u`` in units of the
    interval), the quadratic through three of them where ``has_p`` or ``has_n`` is False,
    the line through ``f0, f1`` where both are.

    Args:
        fm: Force one sample before the interval [N].
        f0: Force at its start [N].
        f1: Force at its end [N].
        fp: Force one sample after it [N].
        rp: Previous interval over this one.
        rn: Next interval over this one.
        has_p: ``fm`` is usable.
        has_n: ``fp`` is usable.
    """
    d = f1 - f0
    a = np.where(has_p, (fm - f0 + d * rp) / (rp * (rp + 1.0)), 0.0)
    b = np.where(has_n, (fp - f1 - d * rn) / (rn * (rn + 1.0)), 0.0)
    both = np.logical_and(has_p, has_n)
    e3 = np.where(both, (b - a) / (1.0 + rn + rp), 0.0)
    e2 = np.where(both, a - e3 * (1.0 - rp), np.where(has_p, a, b))
    return e2, e3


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


class ChangeDetector:
    """A CUSUM test on the normalised innovations: has the innovation variance grown?

    Each update adds the log-likelihood ratio of "the innovation variance is ``ratio`` times
    what the filter predicts" against "it is what the filter predicts",
    ``l = (nis (1 - 1/ratio) - ln ratio) / 2``, to a sum kept at or above 0; the sum crossing
    ``threshold`` is a detected change (then it restarts from 0). On a consistent filter the
    mean time between false alarms is about ``exp(threshold)`` samples (e^12: 1.6e5, 2.7
    minutes at 1 kHz); a change of the parameters that makes the prediction errors grow is
    detected within a few dozen samples of the errors reaching the noise.

    After an alarm the test rests for ``holdoff`` updates (the filter re-learning the
    parameters has large innovations for a while: that is not a new change).

    Args:
        threshold: Alarm level of the sum.
        ratio: Variance ratio the test is tuned to.
        holdoff: Updates after an alarm during which no new one is raised.
    """

    def __init__(self, threshold: float = 12.0, ratio: float = 4.0, holdoff: int = 20):
        self.threshold = float(threshold)
        self.holdoff = int(holdoff)
        self._a = 0.5 * (1.0 - 1.0 / ratio)
        self._b = 0.5 * math.log(ratio)
        self.sum = 0.0
        self.samples = 0
        #: Update counts (1 = the first update) at which the alarms were raised.
        self.alarms: list[int] = []

    def update(self, nis: float) -> bool:
        """Add one normalised innovation squared; True on an alarm.

        Args:
            nis: ``nu^2 / S`` of the update.
        """
        self.samples += 1
        if self.alarms and self.samples - self.alarms[-1] <= self.holdoff:
            return False
        s = self.sum + self._a * nis - self._b
        if not s > 0.0:  # also NaN
            self.sum = 0.0
            return False
        if s > self.threshold:
            self.sum = 0.0
            self.alarms.append(self.samples)
            return True
        self.sum = s
        return False


def reopen_parameters(P: np.ndarray, x: np.ndarray, relative: float) -> np.ndarray:
    """Covariance after a detected change: the parameters' variances raised to at least
    ``(relative x_i)^2`` (damping at least ``relative * 0.1``: it may be near 0), as at the
    start of the filter, so that it re-learns them from the data that follow (repeated
    alarms do not pile up variance).

    Args:
        P: The covariance (5 x 5).
        x: The state (5,).
        relative: Relative standard deviation added to each parameter state.
    """
    P = np.array(P, dtype=float)
    x = np.asarray(x, dtype=float).reshape(5)
    floor = (relative * np.maximum(np.abs(x[2:]), [0.0, 0.1, 0.0])) ** 2
    for i in range(3):
        P[2 + i, 2 + i] = max(P[2 + i, 2 + i], floor[i])
    return P
