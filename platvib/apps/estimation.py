"""Online stiffness estimation: the seed paper's impedance observer (section VII) as an EKF.

The elementary system ``f = m y'' + b y' + k y`` (force ``f`` [N] and position ``y`` [m]
measured; ``m`` [kg], ``b`` [N s/m], ``k`` [N/m] unknown) is observed with the paper's
state ``zeta = (y, y', -k/m, -b/m, 1/m)``::

    y'' = zeta_3 y + zeta_4 y' + zeta_5 f,      zeta_3' = zeta_4' = zeta_5' = 0 (+ random walk)

which is observable unless ``y = y' = 0`` (and, in practice, unless the force is rich enough
to separate ``k`` from ``m``: a constant force or a single pure sine is not).

How it is done:

- **Discretisation.** Over a sample interval the parameters are held and the force is
  linearly interpolated between its samples (first-order hold, the force ``f`` at both ends
  is measured), so the motion is a linear ODE. It is integrated *exactly* (to ~1e-11) by the
  matrix exponential of the motion together with its sensitivity (variational) equations
  and the force ramp, a 10 x 10 system, by a Taylor series (order <= 8, truncation below
  1e-13) with scaling and squaring. The same product gives the EKF Jacobian ``F`` of the
  discrete map at every step (filterpy's own ``predict`` is linear; :class:`ImpedanceEKF`
  overrides ``predict_x``).
  Time steps may be non-uniform.
- **Scaling.** The filter runs in dimensionless units (time in ``1/omega_0``, position in
  the RMS of ``y``, force in ``k_0`` times that) from the warm-up values, so that the
  covariance stays well conditioned over ``k/m`` from 10 to 1e6 s^-2 and beyond.
- **Default initialisation.** A least-squares warm-up (the doubly integrated equation, no
  differentiation of noisy data, for fine sampling; the exact discrete model of a linearly
  interpolated force for coarse sampling; windows of 256, 512, ... samples until a fit is
  trustworthy) gives ``k, b, m`` and the initial velocity; the position noise, unless given,
  is found by covariance matching of the innovations over the warm-up window; then the
  EKF runs from the first sample (the warm-up samples are replayed, so no data are lost).
- **Process noise.** A random walk on the three parameter states, ``drift`` [1/sqrt(s)]
  relative to their warm-up values (so a slowly varying stiffness is tracked), and an
  optional force-measurement noise that drives the motion states.
- **Outputs.** ``k, b, m``, ``f_n = sqrt(k/m)/2pi`` and ``zeta = b/(2 sqrt(k m))``, each with
  its standard deviation from the parameter covariance by the delta method, at every step.
- **Honest failure.** :class:`EstimationError` (or, in the streaming API, the ``problem``
  field of the estimate) for: constant position, constant force (no excitation), a force
  with one spectral line (pure sine; checked on the whole record and on every warm-up
  window), a final relative uncertainty of ``k`` or ``m`` above ``max_relative_std``,
  non-physical or non-finite estimates, a natural frequency above a quarter of the sample
  rate (aliasing), and a mean NIS over the last window far above 1.
- **Limits.** The paper's model has no position offset: ``y`` must be measured from the
  unloaded equilibrium (a constant force is fine, a sensor offset is not). Tracking a
  change needs persistent excitation (a random force tracks a 20 % step within 2 % in
  under 2 s for k/m from 10 to 1e6 s^-2; a slow chirp only while it sweeps near the new
  resonance).

**Arm joints** (:func:`joint_estimate`): a chirp torque at one joint of the *coupled*
linear model (all free DOFs free, integrated exactly, :func:`joint_response`); a 1-DOF
observer on a multi-DOF system converges to the best 1-DOF output-error fit of the joint's
response over the excited band (:func:`one_dof_fit`), which is what the estimate is
compared with, beside the dominant coupled mode and the locked-joint ``K_ii, M_ii``.

Two implementations of the same EKF equations are provided: :class:`ImpedanceEKF` on
filterpy's ``ExtendedKalmanFilter`` and a lean one (:class:`LeanEKF`, the default, about
1.4 times as fast because it skips filterpy's per-step copies and checks; see
``scripts/bench_estimation.py``); a test holds them equal to 1e-9.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from platvib.errors import ArgumentError, DataError, EstimationError

#: Fewest samples a data set must have.
MIN_SAMPLES = 50

#: Most samples :func:`simulate` (and the simulated joint record) will generate: about 100 s
#: of filtering and 0.3 GB of history; more is refused as an argument error.
MAX_SIMULATED_SAMPLES = 1_000_000

#: Names of the reported quantities, in order.
QUANTITIES = ("stiffness", "damping", "mass", "natural_frequency_hz", "damping_ratio")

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
        """Propagate over one step (``dtau`` in the filter's time unit, ``dt`` in seconds)."""
        Q = _process_noise(self.x, dtau, dt, self.q_drift, self.q_force)
        self.x, F = self._prop(self.x, f0, f1, dtau)
        self.P = F @ self.P @ F.T + Q

    def update(self, z: float) -> tuple[float, float]:
        """Measurement update with position ``z``; returns ``(innovation, S)``."""
        P = self.P
        p = P[:, 0].copy()
        S = p[0] + self.r
        nu = z - self.x[0]
        self.x = self.x + p * (nu / S)
        P = P - p[:, None] * (p * (1.0 / S))
        self.P = 0.5 * (P + P.T)
        return nu, S

    def step(self, f0: float, f1: float, dtau: float, dt: float, z: float) -> tuple[float, float]:
        """Predict then update; returns ``(innovation, S)``."""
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

    Same arguments and ``step`` as :class:`LeanEKF`; ``x`` is a 5 x 1 column (filterpy's
    convention). filterpy is imported only when this is called.
    """
    return _filterpy_class()(x0, P0, r, q_drift, q_force)


# ---------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class ObserverSettings:
    """Tuning of the stiffness observer (the defaults need no hand tuning).

    Attributes:
        position_noise: Standard deviation of the position measurement [m]; None: found
            from the data (covariance matching of the innovations over the warm-up).
        force_noise: Standard deviation of the force measurement [N] (process noise).
        drift: Random-walk intensity of the parameter states [1/sqrt(s)], relative to their
            warm-up values (0: constant parameters).
        warmup: First warm-up window [samples]; doubled until the least-squares fit is
            trustworthy, up to ``warmup_max``.
        warmup_max: Largest warm-up window [samples].
        initial_uncertainty: Relative standard deviation of the warm-up parameters in the
            EKF prior.
        max_relative_std: A final relative standard deviation of ``k`` or ``m`` above this
            means insufficient excitation.
        nis_window: Window of the NIS monitor [samples].
        nis_limit: A mean NIS over the last window above this means divergence (1 when
            consistent; an abrupt change of the parameters raises it for a moment, which is
            not reported once the filter has recovered).
        backend: ``"lean"`` (default) or ``"filterpy"``.
    """

    position_noise: float | None = None
    force_noise: float = 0.0
    drift: float = 1e-3
    warmup: int = 256
    warmup_max: int = 16384
    initial_uncertainty: float = 0.3
    max_relative_std: float = 0.05
    nis_window: int = 500
    nis_limit: float = 10.0
    backend: str = "lean"

    def __post_init__(self):
        def bad(name, text):
            raise ArgumentError(f"{text}, got {getattr(self, name)!r}", field=name)

        if self.position_noise is not None and not (
            math.isfinite(self.position_noise) and self.position_noise > 0
        ):
            bad("position_noise", "must be a positive number of metres or None")
        for name in ("force_noise", "drift"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                bad(name, "must be finite and >= 0")
        for name in ("initial_uncertainty", "max_relative_std", "nis_limit"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                bad(name, "must be finite and > 0")
        if self.warmup < MIN_SAMPLES:
            bad("warmup", f"must be at least {MIN_SAMPLES} samples")
        if self.warmup_max < self.warmup:
            bad("warmup_max", "must be >= warmup")
        if self.nis_window < 10:
            bad("nis_window", "must be at least 10 samples")
        if self.backend not in ("lean", "filterpy"):
            bad("backend", "must be 'lean' or 'filterpy'")


# ---------------------------------------------------------------------------- results
def derived(theta: np.ndarray, cov: np.ndarray) -> tuple[dict, dict]:
    """k, b, m, f_n, zeta and their standard deviations from ``(-k/m, -b/m, 1/m)``.

    Args:
        theta: Parameter states ``(a, c, g) = (-k/m, -b/m, 1/m)``, shape (..., 3) [SI].
        cov: Their covariance, shape (..., 3, 3).

    Returns:
        ``(values, std)``: dicts over :data:`QUANTITIES` (delta method for the std).
    """
    theta = np.asarray(theta, dtype=float)
    cov = np.asarray(cov, dtype=float)
    a, c, g = theta[..., 0], theta[..., 1], theta[..., 2]
    z = np.zeros_like(a)
    with np.errstate(invalid="ignore", divide="ignore"):
        sa = np.sqrt(-a)
        values = {
            "stiffness": -a / g,
            "damping": -c / g,
            "mass": 1.0 / g,
            "natural_frequency_hz": sa / (2 * math.pi),
            "damping_ratio": -c / (2 * sa),
        }
        jac = {
            "stiffness": (-1 / g, z, a / g**2),
            "damping": (z, -1 / g, c / g**2),
            "mass": (z, z, -1 / g**2),
            "natural_frequency_hz": (-1 / (4 * math.pi * sa), z, z),
            "damping_ratio": (-c / (4 * sa**3), -1 / (2 * sa), z),
        }
        std = {}
        for name, j in jac.items():
            J = np.stack(j, axis=-1)
            var = np.einsum("...i,...ij,...j->...", J, cov, J)
            std[name] = np.sqrt(np.maximum(var, 0.0))
    return values, std


def _derived_scalar(theta, cov) -> tuple[dict, dict]:
    """:func:`derived` for one sample in plain floats (the streaming path: ~10x faster)."""
    a, c, g = theta
    (p00, p01, p02), (_, p11, p12), (_, _, p22) = cov
    nan = float("nan")
    if g == 0.0 or a >= 0.0:
        return dict.fromkeys(QUANTITIES, nan), dict.fromkeys(QUANTITIES, nan)
    sa = math.sqrt(-a)
    ig = 1.0 / g
    ja, jg = -ig, a * ig * ig  # d k / d(a, g)
    jc, jgb = -ig, c * ig * ig  # d b / d(c, g)
    jm = -ig * ig
    jf = -1.0 / (4 * math.pi * sa)
    jza, jzc = -c / (4 * sa**3), -1.0 / (2 * sa)

    def root(v):
        return math.sqrt(v) if v > 0 else (0.0 if v == 0 else nan)

    values = {
        "stiffness": -a * ig,
        "damping": -c * ig,
        "mass": ig,
        "natural_frequency_hz": sa / (2 * math.pi),
        "damping_ratio": -c / (2 * sa),
    }
    std = {
        "stiffness": root(ja * ja * p00 + 2 * ja * jg * p02 + jg * jg * p22),
        "damping": root(jc * jc * p11 + 2 * jc * jgb * p12 + jgb * jgb * p22),
        "mass": root(jm * jm * p22),
        "natural_frequency_hz": root(jf * jf * p00),
        "damping_ratio": root(jza * jza * p00 + 2 * jza * jzc * p01 + jzc * jzc * p11),
    }
    return values, std


@dataclass(frozen=True)
class Estimate:
    """The observer's estimate at one sample.

    Attributes:
        time: Time of the sample [s] (from the first sample).
        stiffness: k [N/m].
        damping: b [N s/m].
        mass: m [kg].
        natural_frequency_hz: sqrt(k/m)/2pi [Hz].
        damping_ratio: b/(2 sqrt(k m)) [-].
        std: Standard deviation of each of the above, by name.
        samples: Samples used so far.
        nis: Mean normalised innovation squared over the last ``nis_window`` samples.
        problem: Why the numbers cannot be trusted, or None.
    """

    time: float
    stiffness: float
    damping: float
    mass: float
    natural_frequency_hz: float
    damping_ratio: float
    std: dict
    samples: int
    nis: float
    problem: str | None = None

    @property
    def ok(self) -> bool:
        """True when no problem was detected."""
        return self.problem is None

    def to_dict(self) -> dict:
        """The design's JSON document of ``platvib estimate --json`` (plus ``nis``)."""
        doc = {name: float(getattr(self, name)) for name in QUANTITIES}
        doc["std"] = {name: float(self.std[name]) for name in QUANTITIES}
        doc["samples"] = int(self.samples)
        doc["nis"] = float(self.nis)
        return doc


@dataclass(frozen=True, eq=False)
class EstimationResult:
    """A whole estimation run: the history at every sample and the final estimate.

    Attributes:
        time: Sample times [s] from the first sample.
        values: Estimates over time by name (:data:`QUANTITIES`), arrays.
        std: Their standard deviations, arrays.
        parameters: Parameter states ``(-k/m, -b/m, 1/m)`` over time, N x 3 [SI].
        covariance: Their covariance, N x 3 x 3.
        nis: Normalised innovation squared of every sample (NaN for the first).
        position_noise: Position noise std the filter used [m].
        warmup_samples: Samples of the least-squares warm-up.
        final: The final :class:`Estimate`.
    """

    time: np.ndarray
    values: dict
    std: dict
    parameters: np.ndarray
    covariance: np.ndarray
    nis: np.ndarray
    position_noise: float
    warmup_samples: int
    final: Estimate

    def to_dict(self) -> dict:
        """The final estimate as the design's JSON document."""
        return self.final.to_dict()

    def nees(self, stiffness: float, damping: float, mass: float, index: int = -1) -> float:
        """NEES of the parameter states against the truth (chi-square with 3 dof if consistent)."""
        truth = np.array([-stiffness / mass, -damping / mass, 1.0 / mass])
        e = self.parameters[index] - truth
        return float(e @ np.linalg.solve(self.covariance[index], e))


# ---------------------------------------------------------------------------- data
def check_data(
    t, f, y, *, file: str | None = None, names=("t", "f", "y"), first_line: int | None = None
):
    """Validate measured data; returns float arrays ``(t, f, y)``.

    Args:
        t, f, y: Time [s], force [N], position [m].
        file: File name, for messages.
        names: Column names, for messages.
        first_line: File line of the first sample (messages then name file lines, else
            1-based sample numbers).

    Raises:
        DataError: lengths differ, fewer than :data:`MIN_SAMPLES` samples, a non-finite
            value (naming the column and row), or time not strictly increasing.
    """

    def where(i: int) -> str:
        return f"line {i + first_line}" if first_line is not None else f"sample {i + 1}"

    arrays = [np.asarray(v, dtype=float).reshape(-1) for v in (t, f, y)]
    n = {a.size for a in arrays}
    if len(n) != 1:
        raise DataError("columns have different lengths", file=file)
    n = n.pop()
    if n < MIN_SAMPLES:
        raise DataError(f"{n} samples, at least {MIN_SAMPLES} are needed", file=file)
    for name, a in zip(names, arrays):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise DataError(
                f"non-finite value {a[bad[0]]} at {where(bad[0])}"
                + (f" ({bad.size} in all)" if bad.size > 1 else ""),
                file=file,
                field=f"column {name!r}",
            )
    dt = np.diff(arrays[0])
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = bad[0]
        raise DataError(
            f"time must increase strictly: {where(i + 1)} has {arrays[0][i + 1]:.9g} after "
            f"{arrays[0][i]:.9g}",
            file=file,
            field=f"column {names[0]!r}",
        )
    return tuple(arrays)


def load_csv(path, *, time: str = "t", force: str = "f", position: str = "y"):
    """Read a CSV with a header; returns validated arrays ``(t, f, y)``.

    Args:
        path: The CSV file.
        time, force, position: Column names of time [s], force [N] and position [m].

    Raises:
        DataError: the file cannot be read, a column is missing, a value is not a number,
            or :func:`check_data` fails.
    """
    import csv

    path = str(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}", file=path) from None
    except UnicodeDecodeError as exc:
        raise DataError(
            f"not a UTF-8 text CSV file (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})",
            file=path,
        ) from None
    except csv.Error as exc:
        raise DataError(f"not a readable CSV file: {exc}", file=path) from None
    lines = [i + 1 for i, r in enumerate(rows) if r and any(c.strip() for c in r)]
    rows = [rows[i - 1] for i in lines]
    if not rows:
        raise DataError("empty file (a header with columns t, f, y is expected)", file=path)
    header = [h.strip() for h in rows[0]]
    cols = []
    for role, name in (("time", time), ("force", force), ("position", position)):
        if name not in header:
            raise DataError(
                f"missing {role} column {name!r} (columns: {', '.join(header)}; "
                f"rename with --{role})",
                file=path,
                field=f"column {name!r}",
            )
        cols.append(header.index(name))
    data = np.empty((len(rows) - 1, 3))
    for i, row in enumerate(rows[1:]):
        for j, c in enumerate(cols):
            try:
                data[i, j] = float(row[c])
            except (ValueError, IndexError):
                text = row[c] if c < len(row) else ""
                raise DataError(
                    f"line {lines[i + 1]}: {text!r} is not a number",
                    file=path,
                    field=f"column {header[c]!r}",
                ) from None
    return check_data(
        data[:, 0],
        data[:, 1],
        data[:, 2],
        file=path,
        names=(time, force, position),
        first_line=lines[1] if len(lines) > 1 and lines[-1] - lines[1] == len(lines) - 2 else None,
    )


def excitation_problem(t, f, y) -> str | None:
    """Why these data cannot separate k, b and m, or None if they might.

    Checks: constant position (``y = y' = 0``: unobservable), constant force (nothing
    separates the mass), and a force with a single spectral line (a pure sine gives one
    complex ratio ``1/(k - m w^2 + j b w)``: two equations for three unknowns).
    """
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    if np.ptp(y) == 0.0:
        return "position is constant: no motion, the impedance is unobservable (y = y' = 0)"
    if np.ptp(f) <= 1e-12 * max(1.0, float(np.max(np.abs(f)))):
        return "no excitation: the force is constant, so mass and stiffness cannot be separated"
    n = f.size
    win = np.hanning(n)
    spec = np.abs(np.fft.rfft(f * win)) ** 2
    total = spec.sum()
    peak = int(np.argmax(spec))
    line = spec[max(0, peak - 3) : peak + 4].sum()
    if total > 0 and line / total > 0.999:
        dt = float(np.median(np.diff(np.asarray(t, dtype=float))))
        freq = peak / (n * dt)
        return (
            f"insufficient excitation: the force is a single pure sine ({freq:.4g} Hz, "
            f"{100 * line / total:.2f} % of its power), which cannot separate stiffness from "
            "mass; excite with a chirp or a random force"
        )
    return None


# ---------------------------------------------------------------------------- warm-up
@dataclass(frozen=True)
class WarmupFit:
    """Least-squares estimate from the doubly integrated equation of motion.

    Attributes:
        stiffness: k [N/m].
        damping: b [N s/m].
        mass: m [kg].
        velocity0: Velocity at the first sample [m/s].
        relative_se: Relative standard errors of (k, m) from the fit.
        samples: Samples used.
    """

    stiffness: float
    damping: float
    mass: float
    velocity0: float
    relative_se: tuple[float, float]
    samples: int


def _cumtrapz(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(v)
    out[1:] = np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))
    return out


def warmup_fit(t, f, y) -> WarmupFit:
    """A least-squares first estimate of k, b, m (no hand tuning, any k/m).

    Two fits, the more certain physical one wins: the doubly integrated equation
    (:func:`_integral_fit`, good while the sampling is fine against the dynamics) and, for
    uniform sampling, the exact discrete model of a linearly interpolated force
    (:func:`_arx_fit`, good up to a few samples per period, ill-conditioned at very
    fine sampling).

    Raises:
        EstimationError: neither fit is physical (k <= 0 or m <= 0) or both are singular.
    """
    t = np.asarray(t, dtype=float)
    fits, errors = [], []
    for fn in (_integral_fit, _arx_fit):
        try:
            fits.append(fn(t, f, y))
        except EstimationError as exc:
            errors.append(exc.message)
    if not fits:
        raise EstimationError(errors[0])
    return min(fits, key=lambda w: max(w.relative_se))


def _arx_fit(t, f, y) -> WarmupFit:
    """``y_n = a1 y_n-1 + a2 y_n-2 + b0 f_n + b1 f_n-1 + b2 f_n-2`` (exact for a FOH force)."""
    dt = np.diff(t)
    h = float(np.mean(dt))
    if np.ptp(dt) > 1e-6 * h:
        raise EstimationError("discrete-time warm-up needs uniform sampling")
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    A = np.column_stack([y[1:-1], y[:-2], f[2:], f[1:-1], f[:-2]])
    target = y[2:]
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    As = A / scale
    coef, _, rank, _ = np.linalg.lstsq(As, target, rcond=None)
    if rank < 5:
        raise EstimationError("least-squares warm-up is singular: insufficient excitation")
    resid = target - As @ coef
    s2 = float(resid @ resid) / max(target.size - 5, 1)
    cov = np.linalg.pinv(As.T @ As) * s2 / np.outer(scale, scale)
    coef = coef / scale

    def convert(p):
        a1, a2 = p[0], p[1]
        disc = a1 * a1 + 4 * a2
        if disc < 0:
            r = math.sqrt(-a2)
            phi = math.atan2(math.sqrt(-disc), a1)
            c = 2 * math.log(r) / h
            a = -(math.log(r) ** 2 + phi**2) / h**2
        else:
            z1, z2 = (a1 + math.sqrt(disc)) / 2, (a1 - math.sqrt(disc)) / 2
            if z1 <= 0 or z2 <= 0:
                raise EstimationError("discrete-time warm-up has a non-physical pole")
            l1, l2 = math.log(z1) / h, math.log(z2) / h
            c, a = l1 + l2, -l1 * l2
        gain = (p[2] + p[3] + p[4]) / (1 - a1 - a2)
        return np.array([1.0 / gain, -c / (-a * gain), 1.0 / (-a * gain)])  # k, b, m

    kbm = convert(coef)
    k, b, m = kbm
    if not (k > 0 and m > 0) or not np.all(np.isfinite(kbm)):
        raise EstimationError(
            f"least-squares warm-up gives non-physical k = {k:.4g} N/m, m = {m:.4g} kg"
        )
    J = np.zeros((3, 5))
    for j in range(5):
        e = 1e-7 * max(abs(coef[j]), 1e-12)
        p = coef.copy()
        p[j] += e
        try:
            J[:, j] = (convert(p) - kbm) / e
        except (EstimationError, ValueError, ZeroDivisionError):
            J[:, j] = np.inf
    var = np.einsum("ij,jk,ik->i", J, cov, J)
    se = np.sqrt(np.maximum(var, 0.0))
    return WarmupFit(
        stiffness=float(k),
        damping=float(b),
        mass=float(m),
        velocity0=float((y[1] - y[0]) / h),
        relative_se=(float(se[0] / k), float(se[2] / m)),
        samples=int(t.size),
    )


def _integral_fit(t, f, y) -> WarmupFit:
    """Fit ``m y + b I[y] + k II[y] + c0 + c1 t = II[f]`` by least squares.

    ``I`` and ``II`` are single and double time integrals from the first sample, so no noisy
    derivative is formed; the constants carry the initial position and velocity.
    """
    t = np.asarray(t, dtype=float) - float(t[0])
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    i1 = _cumtrapz(y, t)
    i2 = _cumtrapz(i1, t)
    target = _cumtrapz(_cumtrapz(f, t), t)
    A = np.column_stack([y, i1, i2, np.ones_like(t), t])
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    As = A / scale
    coef, _, rank, sv = np.linalg.lstsq(As, target, rcond=None)
    if rank < 5:
        raise EstimationError("least-squares warm-up is singular: insufficient excitation")
    resid = target - As @ coef
    dof = max(t.size - 5, 1)
    s2 = float(resid @ resid) / dof
    cov = np.linalg.pinv(As.T @ As) * s2
    coef = coef / scale
    se = np.sqrt(np.maximum(np.diag(cov), 0.0)) / scale
    m, b, k = coef[0], coef[1], coef[2]
    if not (m > 0 and k > 0) or not math.isfinite(m * k):
        raise EstimationError(
            f"least-squares warm-up gives non-physical k = {k:.4g} N/m, m = {m:.4g} kg"
        )
    y0 = float(y[0])
    v0 = -(coef[4] + b * y0) / m
    return WarmupFit(
        stiffness=float(k),
        damping=float(b),
        mass=float(m),
        velocity0=float(v0),
        relative_se=(float(se[2] / k), float(se[0] / m)),
        samples=int(t.size),
    )


_MATCH_MAX = 1024  # samples used by the noise matching


def _try_window(t, f, y) -> tuple[WarmupFit | None, str]:
    """The warm-up fit of one window, or None and why not."""
    problem = excitation_problem(t, f, y)
    if problem:
        return None, f"{problem} (first {t.size} samples)"
    try:
        fit = warmup_fit(t, f, y)
    except EstimationError as exc:
        return None, f"{exc.message} (first {t.size} samples)"
    if max(fit.relative_se) >= 0.1:
        return None, (
            f"warm-up fit too uncertain (relative s.e. of k {fit.relative_se[0]:.2g}, of m "
            f"{fit.relative_se[1]:.2g}; first {t.size} samples)"
        )
    return fit, "ok"


# ---------------------------------------------------------------------------- the observer
@dataclass(frozen=True)
class _Scales:
    omega: float  # [rad/s]
    y: float  # [m]
    force: float  # [N]

    def theta(self) -> np.ndarray:
        """Diagonal scale from dimensionless to physical parameter states."""
        return np.array([self.omega**2, self.omega, self.y * self.omega**2 / self.force])


class StiffnessObserver:
    """Streaming impedance observer: feed ``step(f, y, dt)`` from a control loop.

    Until the warm-up has a trustworthy fit, :meth:`step` buffers the samples and returns
    None (:attr:`status` says why); then the EKF starts at the first buffered sample,
    replays the buffer and from there on returns an :class:`Estimate` at every step.
    A detected problem does not raise here: it is in ``Estimate.problem`` (call
    :meth:`check` to raise it as :class:`EstimationError`).

    Args:
        settings: :class:`ObserverSettings` (default tuning).
        **overrides: Fields of :class:`ObserverSettings` to change.
    """

    def __init__(self, settings: ObserverSettings | None = None, **overrides):
        settings = settings or ObserverSettings()
        self.settings = replace(settings, **overrides) if overrides else settings
        self._buf_t: list[float] = []
        self._buf_f: list[float] = []
        self._buf_y: list[float] = []
        self._next_try = self.settings.warmup
        self._ekf = None
        self._scales: _Scales | None = None
        self._t = 0.0
        self._f_prev = 0.0
        self._n = 0
        self._nis = deque(maxlen=self.settings.nis_window)
        self._nis_sum = 0.0
        self.status = "warming up"
        self.warmup_samples = 0
        self.position_noise = float("nan")
        self._problem: str | None = None
        self._dt = 0.0  # a typical sample interval [s]

    # -------------------------------------------------------------- public
    @property
    def ready(self) -> bool:
        """True once the EKF runs."""
        return self._ekf is not None

    def step(self, f: float, y: float, dt: float | None = None) -> Estimate | None:
        """Feed one sample: force ``f`` [N], position ``y`` [m], ``dt`` [s] since the last.

        ``dt`` is ignored (may be None) for the very first sample and must be positive after.

        Returns:
            The estimate after this sample, or None while warming up.
        """
        f = float(f)
        y = float(y)
        if not (math.isfinite(f) and math.isfinite(y)):
            raise DataError(f"non-finite sample f={f!r}, y={y!r} at sample {self._n + 1}")
        if self._n == 0 and not self._buf_t:
            t = 0.0
        else:
            if dt is None or not (math.isfinite(dt) and dt > 0):
                raise ArgumentError(f"dt must be a positive number of seconds, got {dt!r}")
            t = (self._buf_t[-1] if self._ekf is None else self._t) + float(dt)
        if self._ekf is None:
            self._buf_t.append(t)
            self._buf_f.append(f)
            self._buf_y.append(y)
            if len(self._buf_t) < self._next_try:
                return None
            self._try_start()
            if self._ekf is None:
                return None
            return self.estimate()
        self._advance(t, f, y)
        return self.estimate()

    def estimate(self) -> Estimate:
        """The current estimate (raises EstimationError while still warming up)."""
        if self._ekf is None:
            raise EstimationError(self.status)
        theta, cov = self._theta()
        values, std = _derived_scalar(theta, cov)
        problem = self._problem or self._state_problem(values, std, final=False)
        mean_nis = self._nis_sum / max(len(self._nis), 1)
        if (
            problem is None
            and len(self._nis) == self._nis.maxlen
            and (mean_nis > self.settings.nis_limit)
        ):
            problem = (
                f"divergence: mean NIS {mean_nis:.3g} over the last {len(self._nis)} samples "
                "(about 1 when consistent)"
            )
        return Estimate(
            time=self._t,
            **{k: float(v) for k, v in values.items()},
            std={k: float(v) for k, v in std.items()},
            samples=self._n,
            nis=mean_nis,
            problem=problem,
        )

    def check(self) -> Estimate:
        """The current estimate, raising :class:`EstimationError` if it cannot be trusted."""
        est = self.estimate()
        problem = est.problem or self._state_problem(
            {k: getattr(est, k) for k in QUANTITIES}, est.std, final=True
        )
        if problem:
            raise EstimationError(problem)
        return est

    # -------------------------------------------------------------- internals
    def _try_start(self) -> None:
        s = self.settings
        t = np.array(self._buf_t)
        f = np.array(self._buf_f)
        y = np.array(self._buf_y)
        n = t.size
        self._next_try = min(2 * n, s.warmup_max)
        fit, why = _try_window(t, f, y)
        if fit is None:
            self.status = why
            if n >= s.warmup_max:  # forget the oldest half and try again when full
                keep = n - n // 2
                self._buf_t = self._buf_t[-keep:]
                self._buf_f = self._buf_f[-keep:]
                self._buf_y = self._buf_y[-keep:]
                self._next_try = s.warmup_max
            return
        self._start(fit, t, f, y)

    def _make_ekf(self, fit: WarmupFit, t, f, y, r: float):
        s = self.settings
        sc = self._scales
        b_tilde = -fit.damping / fit.mass / sc.omega
        x0 = np.array([y[0] / sc.y, fit.velocity0 / (sc.y * sc.omega), -1.0, b_tilde, 1.0])
        u = s.initial_uncertainty
        P0 = np.diag([r, 1.0, u**2, max(u * abs(b_tilde), 0.1) ** 2, u**2])
        q_force = (s.force_noise / sc.force) ** 2
        cls = LeanEKF if s.backend == "lean" else ImpedanceEKF
        return cls(x0, P0, r, q_drift=s.drift**2, q_force=q_force)

    def _start(self, fit: WarmupFit, t, f, y) -> None:
        omega = math.sqrt(fit.stiffness / fit.mass)
        ys = float(np.sqrt(np.mean(y**2)))
        self._scales = _Scales(omega=omega, y=ys, force=fit.stiffness * ys)
        sc = self._scales
        self._d = sc.theta().tolist()
        if self.settings.position_noise is not None:
            r = (self.settings.position_noise / sc.y) ** 2
        else:
            r = self._match_noise(fit, t, f, y)
        self.position_noise = math.sqrt(r) * sc.y
        self.warmup_samples = int(t.size)
        self._ekf = self._make_ekf(fit, t, f, y, r)
        self._t = float(t[0])
        self._f_prev = float(f[0])
        self._n = 1
        for i in range(1, t.size):
            self._advance(float(t[i]), float(f[i]), float(y[i]))
        self._buf_t, self._buf_f, self._buf_y = [], [], []
        self.status = "running"

    def _match_noise(self, fit, t, f, y) -> float:
        """Position noise variance (dimensionless) by covariance matching of innovations.

        Innovations ``nu`` of the second half of (at most) the first ``_MATCH_MAX`` warm-up
        samples: ``r = mean(nu^2) - mean(H P- H^T)``, iterated until it settles.
        """
        n = min(t.size, _MATCH_MAX)
        t, f, y = t[:n], f[:n], y[:n]
        sc = self._scales
        tau = (t - t[0]) * sc.omega
        ft = f / sc.force
        yt = y / sc.y
        r = 1e-4
        half = t.size // 2
        for _ in range(3):
            ekf = self._make_ekf(fit, t, f, y, r)
            ekf.q_drift = 0.0  # the drift would inflate the prior and bias r low
            nu2 = np.empty(t.size - 1)
            prior = np.empty(t.size - 1)
            for i in range(1, t.size):
                nu, S = ekf.step(ft[i - 1], ft[i], tau[i] - tau[i - 1], t[i] - t[i - 1], yt[i])
                nu2[i - 1] = nu * nu
                prior[i - 1] = S - r
            est = float(np.mean(nu2[half:]) - np.mean(prior[half:]))
            est = max(est, 0.05 * float(np.mean(nu2[half:])), 1e-16)
            done = abs(math.log(est / r)) < 0.1
            r = est
            if done:
                break
        return r

    def _advance(self, t: float, f: float, y: float) -> None:
        sc = self._scales
        dt = t - self._t
        self._dt = dt
        nu, S = self._ekf.step(self._f_prev / sc.force, f / sc.force, dt * sc.omega, dt, y / sc.y)
        self._t = t
        self._f_prev = f
        self._n += 1
        nis = nu * nu / S
        if len(self._nis) == self._nis.maxlen:
            self._nis_sum -= self._nis[0]
        self._nis.append(nis)
        self._nis_sum += nis
        self._last_nis = nis
        if self._problem is None and not math.isfinite(nis):
            self._problem = f"divergence: non-finite state at t = {t:.6g} s"

    def _theta(self):
        """Parameter states and covariance in SI units, as plain floats."""
        x = np.asarray(self._ekf.x).reshape(5).tolist()
        P = np.asarray(self._ekf.P)[2:, 2:].tolist()
        d = self._d
        theta = [x[2 + i] * d[i] for i in range(3)]
        cov = [[P[i][j] * d[i] * d[j] for j in range(3)] for i in range(3)]
        return theta, cov

    def _state_problem(self, values, std, *, final: bool) -> str | None:
        k, m, b = values["stiffness"], values["mass"], values["damping"]
        if not (math.isfinite(k) and math.isfinite(m) and math.isfinite(b)):
            return "divergence: non-finite estimates"
        if k <= 0 or m <= 0:
            return f"divergence: non-physical estimate k = {k:.4g} N/m, m = {m:.4g} kg"
        fn = values["natural_frequency_hz"]
        if self._dt > 0 and fn > 0.25 / self._dt:
            return (
                f"natural frequency {fn:.4g} Hz is above a quarter of the sample rate "
                f"{1 / self._dt:.4g} Hz: aliasing makes the estimate unreliable; sample faster"
            )
        if b < -3 * std["damping"]:
            return f"divergence: negative damping b = {b:.4g} +- {std['damping']:.2g} N s/m"
        if final:
            rk, rm = std["stiffness"] / k, std["mass"] / m
            if max(rk, rm) > self.settings.max_relative_std:
                return (
                    f"insufficient excitation: relative std of k {100 * rk:.3g} %, of m "
                    f"{100 * rm:.3g} % (limit {100 * self.settings.max_relative_std:g} %)"
                )
        return None


# ---------------------------------------------------------------------------- batch API
def estimate(
    t,
    f,
    y,
    settings: ObserverSettings | None = None,
    *,
    file: str | None = None,
    names=("t", "f", "y"),
    check: bool = True,
    **overrides,
) -> EstimationResult:
    """Estimate k, b, m from a whole record of force and position.

    Args:
        t: Sample times [s] (strictly increasing, need not be uniform).
        f: Force [N].
        y: Position [m].
        settings: Observer tuning (defaults need none).
        file: Data file name, for messages.
        names: Column names, for messages.
        check: Raise on a detected problem (False: return it in ``final.problem``).
        **overrides: Fields of :class:`ObserverSettings`.

    Returns:
        The history and the final estimate.

    Raises:
        DataError: unusable data.
        EstimationError: insufficient excitation or divergence (if ``check``; always when
            the warm-up finds no trustworthy first estimate, as there is nothing to return).
    """
    t, f, y = check_data(t, f, y, file=file, names=names)
    problem = excitation_problem(t, f, y)
    if problem and check:
        raise EstimationError(problem, file=file)
    obs = StiffnessObserver(settings, **overrides)
    s = obs.settings
    n = t.size
    thetas = np.full((n, 3), np.nan)
    covs = np.full((n, 3, 3), np.nan)
    nis = np.full(n, np.nan)
    # warm-up on growing prefixes
    size = min(s.warmup, n)
    while True:
        fit, why = _try_window(t[:size], f[:size], y[:size])
        if fit is not None or size >= min(n, s.warmup_max):
            break
        size = min(2 * size, n, s.warmup_max)
    if fit is None:
        if not why.startswith(("insufficient", "no excitation", "position")):
            why = f"insufficient excitation: {why}"
        raise EstimationError(why, file=file)
    omega = math.sqrt(fit.stiffness / fit.mass)
    ys = float(np.sqrt(np.mean(y[:size] ** 2)))
    obs._scales = _Scales(omega=omega, y=ys, force=fit.stiffness * ys)
    sc = obs._scales
    if s.position_noise is not None:
        r = (s.position_noise / sc.y) ** 2
    else:
        r = obs._match_noise(fit, t[:size], f[:size], y[:size])
    ekf = obs._make_ekf(fit, t, f, y, r)
    tau = (t - t[0]) * sc.omega
    ft = f / sc.force
    yt = y / sc.y
    d = sc.theta()
    dd = np.outer(d, d)
    thetas[0] = ekf.x.reshape(5)[2:] * d
    covs[0] = np.asarray(ekf.P)[2:, 2:] * dd
    step = ekf.step
    for i in range(1, n):
        nu, S = step(ft[i - 1], ft[i], tau[i] - tau[i - 1], t[i] - t[i - 1], yt[i])
        nis[i] = nu * nu / S
        x = ekf.x
        thetas[i] = x.reshape(5)[2:]
        covs[i] = np.asarray(ekf.P)[2:, 2:]
    thetas[1:] *= d
    covs[1:] *= dd
    values, std = derived(thetas, covs)
    problem = None
    if not np.all(np.isfinite(thetas)):
        bad = int(np.argmax(~np.all(np.isfinite(thetas), axis=1)))
        problem = f"divergence: non-finite state at t = {t[bad] - t[0]:.6g} s"
    else:
        w = min(s.nis_window, n - 1)
        last = float(np.mean(nis[-w:]))
        if last > s.nis_limit:
            problem = (
                f"divergence: mean NIS {last:.3g} over the last {w} samples (about 1 when "
                "consistent)"
            )
    final_values = {k: float(v[-1]) for k, v in values.items()}
    final_std = {k: float(v[-1]) for k, v in std.items()}
    problem = problem or excitation_problem(t, f, y)
    obs._ekf = ekf
    obs._dt = float(np.median(np.diff(t)))
    problem = problem or obs._state_problem(final_values, final_std, final=True)
    w = min(s.nis_window, n - 1)
    final = Estimate(
        time=float(t[-1] - t[0]),
        **final_values,
        std=final_std,
        samples=n,
        nis=float(np.mean(nis[-w:])),
        problem=problem,
    )
    if problem and check:
        raise EstimationError(problem, file=file)
    return EstimationResult(
        time=t - t[0],
        values=values,
        std=std,
        parameters=thetas,
        covariance=covs,
        nis=nis,
        position_noise=math.sqrt(r) * sc.y,
        warmup_samples=size,
        final=final,
    )


# ---------------------------------------------------------------------------- simulation
@dataclass(frozen=True, eq=False)
class SyntheticData:
    """A simulated 1-DOF record for tests and the demo.

    Attributes:
        time: [s]. force: measured force [N]. position: measured position [m].
        position_true: noise-free position [m].
        stiffness: true k at every sample [N/m]. damping: b [N s/m]. mass: m [kg].
        noise: position noise std [m]. force_noise: force noise std [N].
    """

    time: np.ndarray
    force: np.ndarray
    position: np.ndarray
    position_true: np.ndarray
    stiffness: np.ndarray
    damping: float
    mass: float
    noise: float
    force_noise: float

    @property
    def natural_frequency_hz(self) -> np.ndarray:
        """True natural frequency at every sample [Hz]."""
        return np.sqrt(self.stiffness / self.mass) / (2 * math.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        """True damping ratio at every sample."""
        return self.damping / (2 * np.sqrt(self.stiffness * self.mass))

    def truth(self, index: int = -1) -> dict:
        """True values at a sample, by the names of :data:`QUANTITIES`."""
        return {
            "stiffness": float(self.stiffness[index]),
            "damping": float(self.damping),
            "mass": float(self.mass),
            "natural_frequency_hz": float(self.natural_frequency_hz[index]),
            "damping_ratio": float(self.damping_ratio[index]),
        }


def _discrete(k: float, b: float, m: float, dt: float):
    from scipy.linalg import expm

    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[1, 0] = -k / m
    A[1, 1] = -b / m
    A[1, 2] = 1.0 / m
    A[2, 3] = 1.0
    E = expm(A * dt)
    # w = (y, v, f0, (f1 - f0)/dt) -> (y, v):  x1 = Phi x0 + g0 f0 + g1 f1
    phi = E[:2, :2]
    g0 = E[:2, 2] - E[:2, 3] / dt
    g1 = E[:2, 3] / dt
    return phi, g0, g1


def _check_samples(duration: float, rate_hz: float, names=("duration", "rate_hz")) -> int:
    """Samples of a simulated record, refusing more than :data:`MAX_SIMULATED_SAMPLES`."""
    for name, v in zip(names, (duration, rate_hz)):
        if not (math.isfinite(v) and v > 0):
            raise ArgumentError(f"must be a positive number, got {v!r}", field=name)
    n = duration * rate_hz + 1
    if not n <= MAX_SIMULATED_SAMPLES:
        raise ArgumentError(
            f"duration {duration:g} s x rate {rate_hz:g} Hz is {n:.3g} samples; at most "
            f"{MAX_SIMULATED_SAMPLES:,} can be simulated (shorten the duration or lower the rate)",
            field=f"{names[0]}/{names[1]}",
        )
    return int(round(n - 1)) + 1


def chirp(t, f_start_hz: float, f_end_hz: float, amplitude: float = 1.0) -> np.ndarray:
    """Logarithmic chirp force from ``f_start_hz`` to ``f_end_hz`` over the span of ``t`` [N]."""
    t = np.asarray(t, dtype=float) - float(t[0])
    duration = float(t[-1]) if t[-1] > 0 else 1.0
    ratio = f_end_hz / f_start_hz
    if abs(ratio - 1.0) < 1e-12:
        phase = 2 * math.pi * f_start_hz * t
    else:
        lr = math.log(ratio)
        phase = 2 * math.pi * f_start_hz * duration / lr * (ratio ** (t / duration) - 1.0)
    return amplitude * np.sin(phase)


def simulate_response(t, force, stiffness, damping: float, mass: float, y0=0.0, v0=0.0):
    """Exact response of ``m y'' + b y' + k y = f`` to a linearly interpolated force.

    Args:
        t: Sample times [s] (need not be uniform).
        force: Force samples [N].
        stiffness: k [N/m], a number or one value per sample (held over each interval).
        damping: b [N s/m].
        mass: m [kg].
        y0, v0: Initial position [m] and velocity [m/s].

    Returns:
        Position samples [m].
    """
    t = np.asarray(t, dtype=float)
    force = np.asarray(force, dtype=float)
    k_arr = np.broadcast_to(np.asarray(stiffness, dtype=float), t.shape)
    y = np.empty_like(t)
    x = np.array([y0, v0], dtype=float)
    y[0] = y0
    cache: dict = {}
    for i in range(1, t.size):
        dt = t[i] - t[i - 1]
        key = (float(k_arr[i - 1]), round(dt, 15))
        mats = cache.get(key)
        if mats is None:
            mats = cache[key] = _discrete(key[0], damping, mass, dt)
        phi, g0, g1 = mats
        x = phi @ x + g0 * force[i - 1] + g1 * force[i]
        y[i] = x[0]
    return y


def simulate(
    stiffness: float = 1.0e4,
    mass: float = 1.0,
    damping: float | None = None,
    *,
    damping_ratio: float = 0.05,
    duration: float = 10.0,
    rate_hz: float = 1000.0,
    excitation: str = "chirp",
    band_hz: tuple[float, float] | None = None,
    amplitude: float | None = None,
    noise: float = 1e-3,
    force_noise: float = 0.0,
    stiffness_step: float | None = None,
    seed: int = 0,
) -> SyntheticData:
    """Simulate a 1-DOF system under a chirp or random force with sensor noise.

    Args:
        stiffness: k [N/m].
        mass: m [kg].
        damping: b [N s/m]; None: from ``damping_ratio``.
        damping_ratio: zeta, used when ``damping`` is None.
        duration: [s].
        rate_hz: Sample rate [Hz].
        excitation: ``"chirp"`` (logarithmic over ``band_hz``) or ``"random"`` (white).
        band_hz: Chirp band [Hz]; default ``(f_n/5, min(4 f_n, rate/4))``.
        amplitude: Force amplitude [N]; default ``k * 1 mm``.
        noise: Position noise std relative to the RMS of the true position.
        force_noise: Force noise std relative to the RMS of the force.
        stiffness_step: Relative change of k half-way (0.2: +20 %), or None.
        seed: Random seed.
    """
    for name, v in (("stiffness", stiffness), ("mass", mass), ("duration", duration)):
        if not (math.isfinite(v) and v > 0):
            raise ArgumentError(f"must be positive, got {v!r}", field=name)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ArgumentError(f"must be positive, got {rate_hz!r}", field="rate_hz")
    if excitation not in ("chirp", "random"):
        raise ArgumentError(
            f"unknown excitation {excitation!r} (choose chirp or random)", field="excitation"
        )
    _check_samples(duration, rate_hz)
    rng = np.random.default_rng(seed)
    b = 2 * damping_ratio * math.sqrt(stiffness * mass) if damping is None else float(damping)
    n = int(round(duration * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    fn = math.sqrt(stiffness / mass) / (2 * math.pi)
    amp = stiffness * 1e-3 if amplitude is None else float(amplitude)
    if excitation == "chirp":
        lo, hi = band_hz or (fn / 5, min(4 * fn, rate_hz / 4))
        force = chirp(t, lo, hi, amp)
    else:
        force = amp * rng.standard_normal(n)
    k = np.full(n, float(stiffness))
    if stiffness_step is not None:
        k[n // 2 :] *= 1.0 + stiffness_step
    y_true = simulate_response(t, force, k, b, mass)
    sy = noise * float(np.sqrt(np.mean(y_true**2)))
    sf = force_noise * float(np.sqrt(np.mean(force**2)))
    y = y_true + sy * rng.standard_normal(n)
    f_meas = force + sf * rng.standard_normal(n) if sf > 0 else force.copy()
    return SyntheticData(
        time=t,
        force=f_meas,
        position=y,
        position_true=y_true,
        stiffness=k,
        damping=b,
        mass=float(mass),
        noise=sy,
        force_noise=sf,
    )


# ---------------------------------------------------------------------------- arm joints
def joint_response(lin, joint: str, t, torque) -> np.ndarray:
    """Exact deflection of one joint of the coupled linear model under a torque at that joint.

    All free DOFs of ``lin`` move (``M q'' + C q' + K q = e_i tau``, the platform input held
    at zero); the torque is linearly interpolated between its samples, and the motion is
    integrated exactly by the matrix exponential of the model with the torque ramp.

    Args:
        lin: The linear model (:class:`platvib.analysis.linear.LinearModel`).
        joint: A free DOF of the model.
        t: Sample times [s] (need not be uniform).
        torque: Joint torque [N m] (or force [N] at a prismatic DOF).

    Returns:
        The joint's deflection from the equilibrium [rad or m], at rest at ``t[0]``.
    """
    from scipy.linalg import expm

    t = np.asarray(t, dtype=float)
    torque = np.asarray(torque, dtype=float)
    n = lin.n
    i = lin.free_names.index(joint)
    minv_k = np.linalg.solve(lin.M, lin.K)
    minv_c = np.linalg.solve(lin.M, lin.C)
    minv_e = np.linalg.solve(lin.M, np.eye(n)[:, i])
    A = np.zeros((2 * n + 2, 2 * n + 2))
    A[:n, n : 2 * n] = np.eye(n)
    A[n : 2 * n, :n] = -minv_k
    A[n : 2 * n, n : 2 * n] = -minv_c
    A[n : 2 * n, 2 * n] = minv_e
    A[2 * n, 2 * n + 1] = 1.0
    x = np.zeros(2 * n)
    y = np.zeros(t.size)
    cache: dict = {}
    for j in range(1, t.size):
        dt = float(t[j] - t[j - 1])
        key = round(dt, 15)
        mats = cache.get(key)
        if mats is None:
            E = expm(A * dt)
            mats = cache[key] = (
                E[: 2 * n, : 2 * n],
                E[: 2 * n, 2 * n] - E[: 2 * n, 2 * n + 1] / dt,
                E[: 2 * n, 2 * n + 1] / dt,
            )
        phi, g0, g1 = mats
        x = phi @ x + g0 * torque[j - 1] + g1 * torque[j]
        y[j] = x[i]
    return y


def _one_dof_response(t, f, k: float, b: float, m: float) -> np.ndarray:
    """:func:`simulate_response` from rest, by a recursive filter when sampling is uniform."""
    dt = np.diff(t)
    h = float(np.mean(dt))
    if np.ptp(dt) > 1e-9 * h:
        return simulate_response(t, f, k, b, m)
    from scipy.signal import lfilter, lfiltic, ss2tf

    f = np.asarray(f, dtype=float)
    phi, g0, g1 = _discrete(k, b, m, h)
    # x_n = phi x_n-1 + g0 f_n-1 + g1 f_n; with s_n = x_n - g1 f_n a standard state space
    # (s_n+1 = phi s_n + (phi g1 + g0) f_n, y_n = s_n[0] + g1[0] f_n), from s_0 = -g1 f_0
    num, den = ss2tf(phi, (phi @ g1 + g0)[:, None], np.array([[1.0, 0.0]]), [[g1[0]]])
    y = lfilter(num[0], den, f)
    s0 = -g1 * f[0]  # the free response from s_0, by the same recursion
    y0, y1 = s0[0], (phi @ s0)[0]
    free = np.empty_like(f)
    free[0] = y0
    if f.size > 1:
        free[1] = y1
    if f.size > 2:
        free[2:] = lfilter([1.0], den, np.zeros(f.size - 2), zi=lfiltic([1.0], den, [y1, y0]))[0]
    return y + free


def one_dof_fit(t, f, y, start: tuple[float, float, float]) -> dict:
    """The best 1-DOF model of a noise-free record: output-error least squares.

    Minimises ``sum (y - y_1dof(k, b, m))^2`` where ``y_1dof`` is the exact response of
    ``m y'' + b y' + k y = f`` from rest to the same (linearly interpolated) force. This is
    what the observer's estimate converges to on data from a system that is not 1-DOF
    (its innovations are output errors: the motion states carry no process noise).

    Args:
        t, f, y: Time [s], force [N], noise-free position [m].
        start: Starting ``(k, b, m)`` [SI].

    Returns:
        ``stiffness, damping, mass, natural_frequency_hz, damping_ratio`` and
        ``relative_residual`` (RMS of the output error over the RMS of ``y``).
    """
    from scipy.optimize import least_squares

    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    rms = float(np.sqrt(np.mean(y**2)))

    def residual(p):
        k, b, m = np.exp(p)
        return (_one_dof_response(t, f, k, b, m) - y) / rms

    start = np.log(np.maximum(np.asarray(start, dtype=float), 1e-300))
    sol = least_squares(residual, start, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    k, b, m = (float(v) for v in np.exp(sol.x))
    return {
        "stiffness": k,
        "damping": b,
        "mass": m,
        "natural_frequency_hz": math.sqrt(k / m) / (2 * math.pi),
        "damping_ratio": b / (2 * math.sqrt(k * m)),
        "relative_residual": float(np.sqrt(np.mean(sol.fun**2))),
    }


@dataclass(frozen=True, eq=False)
class JointEstimate:
    """Effective stiffness and natural frequency at one joint: estimate vs the linear model.

    A torque at joint ``i`` of the coupled model (all free DOFs free) sees the driving-point
    dynamic stiffness ``D(w) = 1 / H_ii(w)``, ``H_ii = [(K - w^2 M + j w C)^-1]_ii``, which
    is not ``k - m w^2 + j b w`` for any constant ``k, b, m``. The 1-DOF observer therefore
    converges to the best 1-DOF fit of the joint's response over the excited band
    (:attr:`fit`, an output-error fit of the model's own response to the same torque); with
    a chirp over the band of the mode that dominates the joint, that fit lies near the
    mode's modal values (:attr:`mode`: ``f_r``, ``k_r = w_r^2 / phi_ir^2``,
    ``m_r = 1 / phi_ir^2`` with mass-normalised shapes), not at the locked-joint values
    (:attr:`locked`: ``K_ii, M_ii, C_ii``, every other DOF held).

    Attributes:
        joint: Joint (free DOF) name.
        result: The estimation run on the joint's torque and deflection.
        fit: The prediction the estimate must match: the best 1-DOF output-error fit of the
            coupled model's noise-free response to the torque (``stiffness, damping, mass``
            [N m/rad, N m s/rad, kg m^2 for a revolute joint], ``natural_frequency_hz``,
            ``damping_ratio``, ``relative_residual``: RMS output error / RMS response).
        mode: The dominant mode at the joint (largest peak ``phi_ir^2 / (2 zeta_r w_r^2)``
            of ``H_ii``): ``index``, ``natural_frequency_hz``, ``damping_ratio``, modal
            ``stiffness``, ``mass`` and ``damping`` seen at the joint.
        locked: The joint with the other DOFs locked: ``stiffness`` ``K_ii`` (springs and
            gravity), ``spring_stiffness``, ``mass`` ``M_ii``, ``damping`` ``C_ii``,
            ``natural_frequency_hz`` ``sqrt(K_ii/M_ii)/2pi``.
        band_hz: The chirp band [Hz] of the simulated torque (None for measured data).
        model_frequencies_hz: The coupled model's natural frequencies [Hz].
    """

    joint: str
    result: EstimationResult
    fit: dict
    mode: dict
    locked: dict
    band_hz: tuple[float, float] | None
    model_frequencies_hz: np.ndarray

    def errors(self) -> dict:
        """Relative errors of the final estimate against the model's prediction :attr:`fit`."""
        e = self.result.final
        return {name: getattr(e, name) / self.fit[name] - 1.0 for name in QUANTITIES}

    def summary(self) -> str:
        """A readable comparison: estimate, best 1-DOF fit, dominant mode, locked joint."""
        e = self.result.final
        rows = (
            ("natural_frequency_hz", "f_n [Hz]"),
            ("stiffness", "stiffness"),
            ("mass", "inertia"),
            ("damping", "damping"),
            ("damping_ratio", "damping ratio"),
        )
        band = (
            f"chirp {self.band_hz[0]:.4g}-{self.band_hz[1]:.4g} Hz"
            if self.band_hz
            else "measured torque"
        )
        m = self.mode
        lines = [
            f"joint {self.joint} ({band}); coupled model, all free DOFs free",
            f"  {'':14} {'estimate':>11} {'std':>9} {'1-DOF fit':>11} {'error':>8} "
            f"{'mode ' + str(m['index'] + 1):>11} {'locked':>11}",
        ]
        for name, label in rows:
            v = getattr(e, name)
            lines.append(
                f"  {label:14} {v:11.5g} {e.std[name]:9.2g} {self.fit[name]:11.5g} "
                f"{100 * (v / self.fit[name] - 1):+7.2f}% {m[name]:11.5g} "
                f"{self.locked[name]:11.5g}"
            )
        lines.append(
            f"  1-DOF fit output error {100 * self.fit['relative_residual']:.3g} % of the RMS "
            "response (the part of the joint's motion no 1-DOF model explains)"
        )
        lines.append(
            "  coupled model modes [Hz]: "
            + ", ".join(f"{v:.4g}" for v in self.model_frequencies_hz)
        )
        if e.problem:
            lines.append(f"  observer flag: {e.problem}")
            if e.problem.startswith("divergence: mean NIS"):
                lines.append(
                    "  (the joint is not a 1-DOF system: the innovations carry the 1-DOF fit's "
                    "output error, not only sensor noise, so the NIS is high and the std "
                    "understates the error; compare with the 1-DOF fit column)"
                )
        return "\n".join(lines)


def _dominant_mode(lin, i: int) -> tuple[dict, np.ndarray]:
    from platvib.analysis.modes import modes

    md = modes(lin)
    fr = np.asarray(md.natural_frequencies_hz, dtype=float)
    shapes = np.asarray(md.shapes, dtype=float)
    phi2 = shapes[i] ** 2
    w = 2 * math.pi * fr
    # modal damping phi_r^T C phi_r / (2 w_r) of the mass-normalised undamped shapes
    zeta = np.einsum("ir,ij,jr->r", shapes, lin.C, shapes) / (2 * np.maximum(w, 1e-300))
    peak = phi2 / (2 * np.maximum(zeta, 1e-6) * w**2)
    r = int(np.argmax(peak))
    mode = {
        "index": r,
        "natural_frequency_hz": float(fr[r]),
        "damping_ratio": float(zeta[r]),
        "stiffness": float(w[r] ** 2 / phi2[r]),
        "mass": float(1.0 / phi2[r]),
        "damping": float(2 * zeta[r] * w[r] / phi2[r]),
        "peak_share": peak / peak[r],
    }
    return mode, fr


def _mode_band(mode: dict, fr: np.ndarray, rate_hz: float) -> tuple[float, float]:
    """Chirp band around the dominant mode: an octave either side, stopping half-way (on a
    log scale) to a neighbouring mode that contributes 1 % or more of its peak."""
    r = mode["index"]
    f0 = fr[r]
    lo, hi = f0 / 2, 2 * f0
    share = mode["peak_share"]
    for j, fj in enumerate(fr):
        if j == r or share[j] < 0.01:
            continue
        mid = math.sqrt(f0 * fj)
        if fj < f0:
            lo = max(lo, mid)
        else:
            hi = min(hi, mid)
    return float(lo), float(min(hi, rate_hz / 4))


def joint_estimate(
    spec,
    joint: str,
    q=None,
    *,
    config: str | None = None,
    torque=None,
    deflection=None,
    time=None,
    duration: float | None = None,
    rate_hz: float | None = None,
    band_hz: tuple[float, float] | None = None,
    noise: float = 1e-3,
    seed: int = 0,
    settings: ObserverSettings | None = None,
) -> JointEstimate:
    """Estimate the effective stiffness and natural frequency at one joint of a model.

    Without measurements, a chirp torque is applied at the joint of the *coupled* linear
    model from :func:`platvib.analysis.linear.linearize` (all free DOFs free, platform input held)
    and the joint's deflection, integrated exactly (:func:`joint_response`), is measured
    with position noise; with ``torque``, ``deflection`` and ``time`` the measurements are
    used. The 1-DOF observer then estimates ``k, b, m`` of ``tau = m q'' + b q' + k q``.

    What the estimate is compared with: a 1-DOF impedance fit of a multi-DOF system
    converges to the best 1-DOF model of the joint's response over the excited band, so
    the model's prediction is :attr:`JointEstimate.fit`, the output-error least-squares
    fit of the model's own noise-free response to the same torque (:func:`one_dof_fit`).
    With the default chirp (an octave either side of the mode that dominates the joint's
    driving-point response, stopping short of neighbouring modes), that fit and the
    estimate sit at the dominant coupled mode's frequency (``mode``), not at the
    locked-joint ``sqrt(K_ii/M_ii)/2pi`` (``locked``), which can be far off (paper model,
    theta3: estimate 28.6 Hz, mode 28.7 Hz, locked joint 19.3 Hz).

    Args:
        spec: The model (:class:`platvib.model.spec.ModelSpec`).
        joint: A free DOF of the model (e.g. ``"theta2"``).
        q: Arm joint values [rad or m]; default: the configuration ``config``.
        config: Configuration name.
        torque, deflection, time: Measured joint torque [N m], deflection [rad], time [s]
            (deflection from the equilibrium, at rest at the first sample for the fit).
        duration: Simulated time [s]; default 10 s, shortened to keep 50 000 samples.
        rate_hz: Simulation sample rate [Hz]; default ``max(1000, 10 f_r)``.
        band_hz: Chirp band [Hz]; default around the dominant mode (see above).
        noise, seed: Position noise relative to its RMS, random seed (simulation).
        settings: Observer tuning; default ``ObserverSettings(drift=0)`` (the linear model
            is time-invariant, so constant parameters are the matched assumption).

    Raises:
        OutputError: ``joint`` is not a free DOF of the model.
        ArgumentError: only some of ``torque``, ``deflection``, ``time``; too many samples.
    """
    from platvib.analysis.linear import linearize
    from platvib.errors import OutputError

    lin = linearize(spec, q, config=config)
    if joint not in lin.free_names:
        raise OutputError(
            f"unknown joint {joint!r} (free DOFs: {', '.join(lin.free_names)})",
            file=spec.source,
            field="joint",
        )
    i = lin.free_names.index(joint)
    k_ii, m_ii, c_ii = float(lin.K[i, i]), float(lin.M[i, i]), float(lin.C[i, i])
    locked = {
        "stiffness": k_ii,
        "spring_stiffness": float(lin.K_spring[i, i]),
        "mass": m_ii,
        "damping": c_ii,
        "natural_frequency_hz": math.sqrt(max(k_ii, 0.0) / m_ii) / (2 * math.pi),
        "damping_ratio": c_ii / (2 * math.sqrt(k_ii * m_ii)) if k_ii > 0 else float("nan"),
    }
    mode, fr = _dominant_mode(lin, i)
    if not np.all(np.isfinite(fr)) or np.any(fr <= 0):
        raise EstimationError(
            f"the linear model at {joint} is not stable (natural frequencies "
            f"{', '.join(f'{v:.4g}' for v in fr)} Hz): gravity exceeds the springs",
            file=spec.source,
        )
    settings = settings or ObserverSettings(drift=0.0)
    band = None
    if torque is None:
        if deflection is not None or time is not None:
            raise ArgumentError("give torque, deflection and time together", field="torque")
        f_r = mode["natural_frequency_hz"]
        rate_hz = max(1000.0, 10.0 * f_r) if rate_hz is None else float(rate_hz)
        duration = min(10.0, 5e4 / rate_hz) if duration is None else float(duration)
        n = _check_samples(duration, rate_hz)
        band = tuple(band_hz) if band_hz is not None else _mode_band(mode, fr, rate_hz)
        time = np.arange(n) / rate_hz
        torque = chirp(time, band[0], band[1], mode["stiffness"] * 1e-3)
        exact = joint_response(lin, joint, time, torque)
        rng = np.random.default_rng(seed)
        deflection = exact + noise * float(np.sqrt(np.mean(exact**2))) * rng.standard_normal(n)
    elif deflection is None or time is None:
        raise ArgumentError("give torque, deflection and time together", field="torque")
    names = ("time", "torque", "deflection")
    time, torque, deflection = check_data(time, torque, deflection, names=names)
    time = time - time[0]
    result = estimate(time, torque, deflection, settings, names=names, check=False)
    if band is None:
        exact = joint_response(lin, joint, time, torque)
    fit = one_dof_fit(time, torque, exact, (mode["stiffness"], mode["damping"], mode["mass"]))
    mode = {k: v for k, v in mode.items() if k != "peak_share"}
    return JointEstimate(
        joint=joint,
        result=result,
        fit=fit,
        mode=mode,
        locked=locked,
        band_hz=band,
        model_frequencies_hz=fr,
    )


__all__ = [
    "QUANTITIES",
    "Estimate",
    "EstimationResult",
    "ImpedanceEKF",
    "JointEstimate",
    "LeanEKF",
    "ObserverSettings",
    "StiffnessObserver",
    "SyntheticData",
    "WarmupFit",
    "check_data",
    "chirp",
    "derived",
    "estimate",
    "excitation_problem",
    "joint_estimate",
    "joint_response",
    "load_csv",
    "one_dof_fit",
    "simulate",
    "simulate_response",
    "warmup_fit",
]
