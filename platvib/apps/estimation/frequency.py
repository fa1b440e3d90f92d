"""Offline estimation of k, b, m from a whole record: a fit in the frequency domain.

On a whole record the impedance ``f = m y'' + b y' + k y`` is fitted to the discrete Fourier
transforms of force and position over the excited bins, with the record's transient (the
leakage of a record that does not start and end at rest) as extra unknowns, so nothing is
windowed away. Three intersample models, chosen by the data unless the caller says:

- ``"band-limited"``: force and position are samples of band-limited continuous signals
  (an analogue force, a smooth chirp, a random force through an anti-alias filter). For the
  Fourier coefficients over the record ``[0, T)`` the equation of motion gives exactly
  ``F_k = (k + b s_k + m s_k^2) Y_k + T(s_k)``, ``s_k = j w_k``, where ``T`` is a real
  polynomial carrying the jumps of ``y, y'`` and ``f`` at the record's ends (degree 3 here,
  which also absorbs the first terms of their aliasing). Iteratively reweighted linear least
  squares (weights ``1/|k - m w^2 + j b w|``: the residual is then an output error in metres).
- ``"zoh"``: the force is held constant over each sample period (a DAC): the exact
  discretisation of the motion under a held force gives ``Y = B(z)/A(z) F + T(z)/A(z)``;
  fitted by variable projection (``k, b, m`` nonlinear, the transient polynomial linear).
- ``"foh"``: the force is linear between its samples (the same, with the ramp's exact
  discretisation).

With ``hold="auto"`` all three are fitted and the one with the smallest residual wins (the
band-limited one unless another is clearly better); a record is then told by its own
residual spectrum whether its force was held by a DAC.

Uncertainty: the output-error least-squares covariance (its Jacobian holds the model's
response, not the noisy measured ``Y``), and the heteroscedasticity-consistent (HC2)
sandwich of the same fit for a noise that is not the same at every frequency; the larger of
the two. A model error that depends on frequency (the wrong intersample model, a non-1-DOF
system, aliasing) is tested by comparing the lower and the upper half of the excited bins
with the whole fit (:func:`_band_split`: linearised at the whole fit, each bin weighed by
its own noise variance; chi-square with 3 dof at 99.9 %): where they disagree the
standard deviations are widened to cover the difference, with a warning, so a wrong model
widens the band (or is refused) instead of giving a tight one around a wrong value. A hold
the user forces is fitted beside the others: where the record fits another clearly better
and the two estimates differ by more than 3 sigma, the std is widened to cover the
difference, with a warning (:func:`_other_hold`). A residual that still follows the
model's response (:mod:`platvib.apps.estimation.modelcheck`: a second mass, a nonlinear
spring) widens the std past its 99.9 % point and is refused past twice its dof.

Gaps and non-uniform steps: the record is cut into uniformly sampled segments (a step more
than ``1e-4`` relative from the median starts a new one); each segment has its own transform
and transient, all share ``k, b, m``. Segments shorter than :data:`MIN_SEGMENT` are dropped
(with a warning); if none is left the fit refuses and the EKF is the estimator to use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from platvib.apps.estimation.modelcheck import RELATIVE_FLOOR, chi2_quantile, structure_test
from platvib.apps.estimation.results import QUANTITIES, derived
from platvib.apps.estimation.synthetic import _discrete
from platvib.errors import ArgumentError, EstimationError, HoldRejectedError

__all__ = ["HOLDS", "MIN_SEGMENT", "FrequencyFit", "frequency_fit", "uniform_segments"]

#: Intersample models of the force.
HOLDS = ("band-limited", "zoh", "foh")
#: Fewest samples of a uniformly sampled segment the fit uses.
MIN_SEGMENT = 256
_MIN_BINS = 32  # fewest excited bins the fit uses
_EXCITED = 1e-3  # a bin is excited when |F_k|^2 exceeds this fraction of the segment's peak
_NYQUIST_USE = 0.49  # highest bin used, as a fraction of the sample rate
_T_DEGREE = 3  # degree of the transient polynomial in z^-1 (held and ramped forces)
# degree of the band-limited transient in s: the ends' jumps alias as cot(w h / 2), whose
# odd series a degree 3 truncates too early for a force that reaches 0.45 f_s
_T_DEGREE_BL = 7
_PREFER_DEFAULT = 0.95  # another hold wins only with a residual variance below this ratio


def uniform_segments(t, *, tol: float = 1e-4) -> list[slice]:
    """Slices of ``t`` over which the sample interval is uniform (within ``tol`` relative).

    Args:
        t: Strictly increasing sample times [s].
        tol: Relative tolerance on the sample interval against the record's median.

    Returns:
        The uniformly sampled runs, in order (single samples included).
    """
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    h = float(np.median(dt))
    breaks = np.flatnonzero(np.abs(dt - h) > tol * h) + 1
    edges = [0, *breaks.tolist(), t.size]
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a]


@dataclass(frozen=True, eq=False)
class _Bins:
    """The excited bins of all segments, stacked (weights make every bin's noise equal)."""

    omega: np.ndarray  # [rad/s]
    F: np.ndarray
    Y: np.ndarray
    weight: np.ndarray  # sqrt(N) of the segment
    segment: np.ndarray  # index of the segment of each bin
    segments: int
    h: float

    def take(self, keep: np.ndarray) -> _Bins:
        seg = self.segment[keep]
        _, seg = np.unique(seg, return_inverse=True)
        return _Bins(
            self.omega[keep],
            self.F[keep],
            self.Y[keep],
            self.weight[keep],
            seg,
            int(seg.max()) + 1 if seg.size else 0,
            self.h,
        )


def _bins(t, f, y, segments: list[slice], h: float) -> _Bins:
    parts = []
    for j, sl in enumerate(segments):
        n = sl.stop - sl.start
        Fk = np.fft.rfft(f[sl]) / n
        Yk = np.fft.rfft(y[sl]) / n
        w = 2 * math.pi * np.arange(Fk.size) / (n * h)
        P = np.abs(Fk) ** 2
        P[0] = 0.0
        sel = (P > _EXCITED * P.max()) & (w < _NYQUIST_USE * 2 * math.pi / h)
        sel[0] = False
        parts.append((w[sel], Fk[sel], Yk[sel], np.full(sel.sum(), math.sqrt(n)), j))
    return _Bins(
        np.concatenate([p[0] for p in parts]),
        np.concatenate([p[1] for p in parts]),
        np.concatenate([p[2] for p in parts]),
        np.concatenate([p[3] for p in parts]),
        np.concatenate([np.full(p[0].size, p[4]) for p in parts]),
        len(parts),
        h,
    )


def _transient_columns(bins: _Bins, x: np.ndarray, deg: int = _T_DEGREE) -> np.ndarray:
    """Columns of a real polynomial of degree ``deg`` in ``x`` (per bin), one set per
    segment."""
    cols = np.zeros((bins.omega.size, bins.segments * (deg + 1)), dtype=complex)
    for j in range(deg + 1):
        cols[np.arange(bins.omega.size), bins.segment * (deg + 1) + j] = x**j
    return cols


def _lstsq(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares by a QR factorisation of the column-scaled matrix (a few times faster
    than the SVD of ``np.linalg.lstsq`` on these tall, well scaled systems)."""
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    Q, R = np.linalg.qr(A / scale)
    return np.linalg.solve(R, Q.T @ b) / scale


def _real(A: np.ndarray) -> np.ndarray:
    return np.concatenate([A.real, A.imag])


def _sandwich(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Heteroscedasticity-consistent (HC2) covariance of a least-squares fit whose rows are
    the real then the imaginary parts of the bins: each bin's own squared residual, over
    one minus its leverage, in place of a common variance (a noise that is not the same at
    every frequency; unlike a jackknife over blocks of bins it is not thrown by the few
    bins near the resonance that carry most of the information).

    Args:
        J: Jacobian (2 n_bins x p), columns already scaled.
        r: Residuals (2 n_bins,).
    """
    n = r.size // 2
    G = np.linalg.pinv(J.T @ J)
    h = np.einsum("ij,jk,ik->i", J, G, J)
    u = (r[:n] ** 2 + r[n:] ** 2) / np.maximum(2.0 - h[:n] - h[n:], 1e-3)
    u = np.concatenate([u, u])
    return G @ ((J * u[:, None]).T @ J) @ G


def _fit_band_limited(bins: _Bins, iterations: int = 6, refine: int = 4):
    """``F = (k + b s + m s^2) Y + T(s)``; ``(kbm, cov, s2)``.

    Started by reweighted linear least squares (weights ``1/D``, an output error), then
    Gauss-Newton on the output error itself, ``r = Y - (F - T) / D``: its Jacobian holds
    the model's response, not the measured ``Y`` whose noise would otherwise pass for
    information (the reweighted fit's own covariance was up to 10 times too small where
    ``Y`` is mostly noise, above the resonance).
    """
    s = 1j * bins.omega
    wref = math.pi / bins.h
    C = _transient_columns(bins, s / wref, _T_DEGREE_BL)
    A = np.column_stack([bins.Y, s * bins.Y, s * s * bins.Y, C])
    wgt = bins.weight.astype(complex)
    for _ in range(iterations):
        p = _lstsq(_real(A * wgt[:, None]), _real(bins.F * wgt))
        D = p[0] + p[1] * s + p[2] * s * s
        if not np.all(np.abs(D) > 0):
            raise EstimationError("frequency fit: the impedance vanishes at an excited bin")
        wgt = bins.weight / D  # residual (F - D Y - T)/D: an output error [m]
    S = np.column_stack([np.ones_like(s), s, s * s])
    for _ in range(refine + 1):
        D = S @ p[:3]
        if not np.all(np.abs(D) > 0):
            raise EstimationError("frequency fit: the impedance vanishes at an excited bin")
        model = (bins.F - C @ p[3:]) / D  # the model's Y
        w = bins.weight[:, None]
        J = _real(np.column_stack([S * (model / D)[:, None], C / D[:, None]]) * w)
        r = _real((bins.Y - model) * bins.weight)
        scale = np.linalg.norm(J, axis=0)
        scale[scale == 0] = 1.0
        if _ == refine:
            break
        Q, R = np.linalg.qr(J / scale)
        p = p - np.linalg.solve(R, Q.T @ r) / scale
    dof = max(r.size - p.size, 1)
    s2 = float(r @ r) / dof
    Js = J / scale
    cov = np.linalg.pinv(Js.T @ Js)[:3, :3] / np.outer(scale[:3], scale[:3])
    hc = _sandwich(Js, r)[:3, :3] / np.outer(scale[:3], scale[:3])
    return p[:3], cov * s2, s2, hc, (Js, r)


def _discrete_poly(m: float, b: float, k: float, h: float, hold: str):
    """``A(z^-1) = 1 + a1 z^-1 + a2 z^-2`` and ``B(z^-1)`` of the exact discretisation."""
    phi, g0, g1 = _discrete(m, b, k, h)  # x+ = phi x + g0 f_n + g1 f_n+1 (force linear)
    if hold == "zoh":  # held: the whole input on f_n
        g0, g1 = g0 + g1, np.zeros(2)
    a = np.array([1.0, -np.trace(phi), np.linalg.det(phi)])

    def row(g):  # first row of adj(zI - phi) g: coefficients of z^1, z^0
        return np.array([g[0], -phi[1, 1] * g[0] + phi[0, 1] * g[1]])

    n0, n1 = row(g0), row(g1)
    return a, np.array([n1[0], n0[0] + n1[1], n0[1]])


def _fit_discrete(bins: _Bins, hold: str, start):
    """Exact discrete model under a held or ramped force, by variable projection."""
    from scipy.optimize import least_squares

    zi = np.exp(-1j * bins.omega * bins.h)
    T = _transient_columns(bins, zi)

    # log k, b / b_ref, log m: damping is linear (b = 0, an undamped system, and a slightly
    # negative fit stay reachable; in log b the fit stuck at its floor with a zero std)
    start = np.asarray(start, dtype=float)
    b_ref = math.sqrt(max(start[0], 1e-300) * max(start[2], 1e-300))

    def kbm_of(q):
        return np.array([math.exp(q[0]), b_ref * q[1], math.exp(q[2])])

    def parts(q):  # unprojected output error and the transient's weighted columns
        k, b, m = kbm_of(q)
        a, bn = _discrete_poly(m, b, k, bins.h, hold)
        Az = a[0] + a[1] * zi + a[2] * zi * zi
        Bz = bn[0] + bn[1] * zi + bn[2] * zi * zi
        wgt = bins.weight / Az  # (A Y - B F - T)/A: an output error [m]
        return _real((Az * bins.Y - Bz * bins.F) * wgt), _real(T * wgt[:, None])

    def residual(q):
        e, Tw = parts(q)
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(Tw))):
            return np.full(e.size, 1e300)
        return e - Tw @ _lstsq(Tw, e)

    q0 = np.array(
        [math.log(max(start[0], 1e-300)), start[1] / b_ref, math.log(max(start[2], 1e-300))]
    )
    with np.errstate(all="ignore"):
        sol = least_squares(residual, q0, method="lm", xtol=1e-13, ftol=1e-13, gtol=1e-13)
    kbm = kbm_of(sol.x)
    if not np.all(np.isfinite(kbm)):
        raise EstimationError(f"frequency fit ({hold}) did not converge")
    r = sol.fun
    n_par = 3 + T.shape[1]
    s2 = float(r @ r) / max(r.size - n_par, 1)
    J = sol.jac  # d r / d(log k, b / b_ref, log m): well scaled, unlike d r / d(k, b, m)
    g = np.array([kbm[0], b_ref, kbm[2]])  # d(k, b, m) / dq
    cov = np.linalg.pinv(J.T @ J) * s2 * np.outer(g, g)
    return kbm, cov, s2, _sandwich(J, r) * np.outer(g, g), _full_jacobian(parts, sol.x)


def _full_jacobian(parts, q):
    """Jacobian of the residual in all the unknowns (``log k, log b, log m`` and the
    transient, which variable projection eliminated), column-scaled, and the residual."""
    e, Tw = parts(q)
    c = _lstsq(Tw, e)
    cols = []
    for i in range(q.size):
        dq = np.zeros(q.size)
        dq[i] = 1e-6
        ep, Tp = parts(q + dq)
        em, Tm = parts(q - dq)
        cols.append(((ep - Tp @ c) - (em - Tm @ c)) / 2e-6)
    J = np.column_stack([*cols, -Tw])
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0] = 1.0
    return J / scale, e - Tw @ c


def _fit(bins: _Bins, hold: str, start=None):
    if hold == "band-limited":
        return _fit_band_limited(bins)
    if start is None:
        start = _fit_band_limited(bins)[0]
    start = np.abs(np.asarray(start, dtype=float))
    start[1] = max(start[1], 1e-6 * math.sqrt(start[0] * start[2]))
    return _fit_discrete(bins, hold, start)


_CHI2_3_999 = 16.27  # 99.9 % point of chi-square with 3 degrees of freedom


def _noise_variance(bins: _Bins, kbm, r: np.ndarray) -> np.ndarray:
    """Each bin's own noise variance in the output-error metric (real and imaginary rows).

    Sensor noise on the position is white (the same variance at every bin); noise on the
    force reaches the output error through the response, ``|H|^2`` times its own. The
    squared residuals are fitted (non-negative least squares) by ``a + c |H(w)|^2``: a
    smooth, two-parameter variance that a localised model error does not pass for noise.
    """
    from scipy.optimize import nnls

    n = r.size // 2
    k, b, m = kbm
    H2 = 1.0 / np.abs(k - m * bins.omega**2 + 1j * b * bins.omega) ** 2
    wgt2 = bins.weight**2
    u = (r[:n] ** 2 + r[n:] ** 2) / 2.0 / wgt2  # per real row, without the segment weight
    A = np.column_stack([np.ones(n), H2 / H2.max()])
    coef, _ = nnls(A, u)
    var = (A @ coef) * wgt2
    if not np.any(var > 0):
        var = np.full(n, max(float(np.mean(u * wgt2)), 1e-300))
    var = np.maximum(var, 1e-12 * var.max())
    # no less than the structure test's floor relative to the response (round-off and the
    # transient's truncation on a noise-free record are no noise to weigh bins by)
    model = np.abs(bins.Y - (r[:n] + 1j * r[n:]) / bins.weight)
    var = np.maximum(var, 0.5 * (RELATIVE_FLOOR * model * bins.weight) ** 2)
    return np.concatenate([var, var])


def _band_split(bins: _Bins, fit) -> tuple[float, np.ndarray]:
    """Agreement of the lower and the upper half of the band with the whole fit.

    Linearised at the whole fit (``J``: the Jacobian of the residual ``r`` in every unknown,
    the transient's included), a half ``H`` moves the estimate by ``d = G_H J_H^T r_H``
    (``G_H = (J_H^T J_H)^-1``); ``d = A e`` with ``A = G_H J_H^T S_H - G J^T`` for the noise
    ``e``, so its covariance is ``A diag(v) A^T`` with ``v`` each bin's own noise variance
    (:func:`_noise_variance`). ``chi2 = d^T Cov(d)^-1 d`` over ``(k, b, m)`` is chi-square
    with 3 dof when the record follows the model across its band. A half that alone does
    not determine a parameter adds no weight to it (its ``d`` has a large variance), and no
    refit is needed: a noise-dominated half (far above the resonance, where the position is
    mostly sensor noise) is judged by the noise it holds, not refused because its own fit
    wanders off. Returns the larger chi-square and the larger ``|d|`` per parameter (in
    ``k, b, m``).
    """
    kbm = np.asarray(fit[0], dtype=float)
    J, r = fit[4]
    n = bins.omega.size
    v = _noise_variance(bins, kbm, r)
    G = np.linalg.pinv(J.T @ J)
    # the discrete fits' Jacobian is in log k, log b, log m; the band-limited one in k, b, m
    # scaled: both map to k, b, m by their first three columns' own scale
    order = np.argsort(bins.omega, kind="stable")
    half = order.size // 2
    worst, spread = 0.0, np.zeros(3)
    to_kbm = _to_kbm(bins, fit)
    for idx in (order[:half], order[half:]):
        rows = np.concatenate([idx, idx + n])
        JH = J[rows]
        GH = np.linalg.pinv(JH.T @ JH)
        A = -(G @ J.T)
        A[:, rows] += GH @ JH.T
        d = (A @ r)[:3]
        C = ((A * v) @ A.T)[:3, :3]
        w, V = np.linalg.eigh(0.5 * (C + C.T))
        ok = w > 1e-10 * max(w.max(), 1e-300)
        proj = V[:, ok].T @ d
        chi2 = float(np.sum(proj**2 / w[ok]))
        if np.isfinite(chi2) and chi2 > worst:
            worst = chi2
        # a half's move counts towards the widening only in the parameters it determines
        # alone (to 10 %): elsewhere its move is its noise, not a model error
        s2 = float(r @ r) / max(r.size - J.shape[1], 1)
        sd_half = to_kbm * np.sqrt(np.maximum(np.diag(GH)[:3] * s2, 0.0))
        told = sd_half < 0.1 * np.abs(kbm)
        spread = np.maximum(spread, np.where(told, np.abs(to_kbm * d), 0.0))
    return worst, spread


def _to_kbm(bins: _Bins, fit) -> np.ndarray:
    """Factor from the first three columns of the fit's scaled Jacobian to ``k, b, m``."""
    kbm, cov = np.asarray(fit[0], dtype=float), fit[1]
    J, r = fit[4]
    s2 = float(r @ r) / max(r.size - J.shape[1], 1)
    cov_J = np.linalg.pinv(J.T @ J)[:3, :3] * s2
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.sqrt(np.diag(cov) / np.diag(cov_J))
    return np.where(np.isfinite(f), f, 0.0) if kbm.size else f


@dataclass(frozen=True, eq=False)
class FrequencyFit:
    """The frequency-domain estimate of a whole record.

    Attributes:
        values: ``k, b, m, f_n, zeta`` by the names of :data:`QUANTITIES` [SI].
        std: Their standard deviations (the larger of least squares and the sandwich,
            widened where the halves of the band disagree).
        covariance: Covariance of ``(k, b, m)`` behind ``std``.
        hold: The intersample model used.
        residuals: Residual variance of every hold model fitted, by name (output error).
        inflation: Factor by which the sandwich and the band test widened the std of
            ``(k, b, m)`` (1: the record agrees with the model across its band).
        band_hz: Lowest and highest excited frequency used [Hz].
        bins: Excited bins used.
        samples: Samples in the segments used.
        segments: Uniformly sampled segments used.
        warnings: Things a user must know (dropped segments, widened uncertainty, ...).
    """

    values: dict
    std: dict
    covariance: np.ndarray
    hold: str
    residuals: dict
    inflation: tuple[float, float, float]
    band_hz: tuple[float, float]
    bins: int
    samples: int
    segments: int
    warnings: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict:
        """The JSON document of ``platvib estimate --json`` for this method."""
        doc = {name: float(self.values[name]) for name in QUANTITIES}
        doc["std"] = {name: float(self.std[name]) for name in QUANTITIES}
        doc["samples"] = int(self.samples)
        doc["hold"] = self.hold
        doc["band_hz"] = [float(v) for v in self.band_hz]
        doc["bins"] = int(self.bins)
        doc["segments"] = int(self.segments)
        doc["residual_variance"] = {k: float(v) for k, v in self.residuals.items()}
        doc["uncertainty_inflation"] = [float(v) for v in self.inflation]
        doc["warnings"] = list(self.warnings)
        return doc


def _to_theta(kbm, cov):
    """``(k, b, m)`` and covariance -> ``(-k/m, -b/m, 1/m)`` and covariance."""
    k, b, m = kbm
    J = np.array([[-1 / m, 0, k / m**2], [0, -1 / m, b / m**2], [0, 0, -1 / m**2]])
    return np.array([-k / m, -b / m, 1 / m]), J @ cov @ J.T


def _choose(bins: _Bins, hold: str):
    """Fit every hold; returns ``(hold, fit, residuals, other, failed)``: the requested
    hold (the best-fitting one for ``auto``), its fit, the residual variance of each hold
    fitted, the hold the residuals prefer with its fit (``None`` when it is the one
    returned), and the error of a requested hold whose fit failed (its fit is then None)."""
    fits = {"band-limited": _fit(bins, "band-limited")}
    failed = None
    for name in ("zoh", "foh"):
        try:
            fits[name] = _fit(bins, name, fits["band-limited"][0])
        except (EstimationError, np.linalg.LinAlgError, ValueError) as exc:
            if name == hold:
                failed = exc
    residuals = {name: fit[2] for name, fit in fits.items()}
    best = min(residuals, key=residuals.get)
    if residuals[best] > _PREFER_DEFAULT * residuals["band-limited"]:
        best = "band-limited"
    chosen = best if hold == "auto" else hold
    other = None if best == chosen else (best, fits[best])
    # holds the residuals cannot tell from the one they chose (a hold the user gives is
    # taken as known: only a clearly better one is held against it, by _other_hold)
    if hold == "auto" and chosen in residuals:
        rivals = tuple(
            (name, fit[0])
            for name, fit in fits.items()
            if name != chosen
            and (other is None or name != other[0])
            and fit[2] < residuals[chosen] / _PREFER_DEFAULT
        )
    else:
        rivals = ()
    return chosen, fits.get(chosen), residuals, other, failed, rivals


def _rival_holds(kbm, cov, rivals, chosen: str) -> tuple[np.ndarray, list[str]]:
    """Where another hold fits the record as well as the chosen one (residual variance
    within :data:`_PREFER_DEFAULT`) and its estimate differs by more than 3 sigma, the
    std that covers the difference and the warning saying so. The holds differ mainly in
    the gain near the resonance (``sinc^2(w h / 2)`` between a held, a ramped and a smooth
    force); a lightly damped or undamped record, whose information is all at its
    resonance, absorbs that gain into ``k`` and ``m`` together and cannot show it in its
    residual: the choice is then a model uncertainty, not a measured fact."""
    cover, said = np.zeros(3), []
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    for name, kbm_other in rivals:
        d = np.abs(np.asarray(kbm_other, dtype=float) - kbm)
        if not np.all(np.isfinite(d)):
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            sigmas = float(np.max(np.where(sd > 0, d / sd, np.where(d > 0, np.inf, 0.0))))
        if sigmas <= 3.0:
            continue
        cover = np.maximum(cover, d)
        said.append(
            f"the record fits the {name} hold as well as the {chosen} hold (their residuals "
            f"cannot tell them apart) and their estimates differ by up to {sigmas:.3g} sigma: "
            f"std widened to cover the difference (if the force's intersample behaviour is "
            f"known, say it with hold=)"
        )
    return cover, said


def _other_hold(kbm, cov, residuals, chosen: str, other) -> tuple[np.ndarray, list[str]]:
    """Where a forced hold fits the record worse than another, the std that covers the
    difference of the two estimates (per parameter) and the warning saying so."""
    if other is None:
        return np.zeros(3), []
    best, (kbm_best, *_rest) = other
    ratio = residuals[chosen] / residuals[best]
    d = np.abs(np.asarray(kbm_best) - kbm)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        sigmas = float(np.max(np.where(sd > 0, d / sd, np.inf)))
    if ratio < 1.0 / _PREFER_DEFAULT or sigmas <= 3.0:
        return np.zeros(3), []
    return d, [
        f"the record fits the {best} hold better than the requested {chosen} (residual "
        f"variance {ratio:.3g}x lower): their estimates differ by up to {sigmas:.3g} sigma; "
        f"std widened to cover the difference (hold='auto' lets the record choose)"
    ]


def frequency_fit(t, f, y, *, hold: str = "auto", max_relative_std: float = 0.05) -> FrequencyFit:
    """Estimate k, b, m from a whole record in the frequency domain (module docstring).

    Args:
        t: Sample times [s] (strictly increasing; gaps and non-uniform steps cut segments).
        f: Force [N].
        y: Position [m], from the unloaded equilibrium.
        hold: ``"auto"`` (chosen by the residuals), or one of :data:`HOLDS`.
        max_relative_std: Refuse when the std of ``k`` or ``m`` exceeds this fraction.

    Returns:
        The estimate with its uncertainty, the hold used and the residual of every hold.

    Raises:
        ArgumentError: unknown ``hold``.
        EstimationError: no uniformly sampled segment of :data:`MIN_SEGMENT` samples, too
            few excited bins, a non-physical or too uncertain fit, a natural frequency
            above half the sample rate.
        HoldRejectedError: the fit refuses a forced ``hold`` but takes the record with the
            hold the record prefers (named in the message and in ``fits``).
    """
    if hold != "auto" and hold not in HOLDS:
        raise ArgumentError(
            f"unknown hold {hold!r} (choose auto, {', '.join(HOLDS)})", field="hold"
        )
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    h = float(np.median(np.diff(t)))
    segs = uniform_segments(t)
    used = [s for s in segs if s.stop - s.start >= MIN_SEGMENT]
    warnings = []
    if not used:
        raise EstimationError(
            f"frequency fit needs a uniformly sampled run of {MIN_SEGMENT} samples; the "
            f"longest is {max(s.stop - s.start for s in segs)} (use method='ekf')"
        )
    dropped = t.size - sum(s.stop - s.start for s in used)
    if len(segs) > 1:
        warnings.append(
            f"the record has {len(segs) - 1} gap(s) or irregular step(s): fitted as "
            f"{len(used)} uniform segment(s)" + (f", {dropped} samples left out" if dropped else "")
        )
    with np.errstate(all="ignore"):
        bins = _bins(t, f, y, used, h)
        if bins.omega.size < _MIN_BINS:
            raise EstimationError(
                f"insufficient excitation: {bins.omega.size} excited frequency bins (need "
                f"{_MIN_BINS}); excite with a chirp or a random force"
            )
        chosen, fit, residuals, other, failed, rivals = _choose(bins, hold)
    try:
        return _checked(
            bins,
            h,
            chosen,
            fit,
            residuals,
            other,
            failed,
            used,
            warnings,
            max_relative_std,
            rivals,
        )
    except EstimationError as exc:
        # the hold the record's residuals prefer, for an estimator that takes over
        exc.record_hold = min(residuals, key=residuals.get) if other is None else other[0]
        raise


def _checked(
    bins, h, chosen, fit, residuals, other, failed, used, warnings, max_relative_std, rivals=()
):
    """:func:`_finish`, or the refusal of a forced hold the record rejects."""
    try:
        if failed is not None:
            raise failed
        return _finish(
            bins, h, chosen, fit, residuals, other, used, warnings, max_relative_std, rivals
        )
    except EstimationError as exc:
        if other is None:
            raise
        try:  # would the record's own hold be taken?
            _finish(bins, h, *other, residuals, None, used, [], max_relative_std)
        except EstimationError:
            raise exc from None
        raise HoldRejectedError(
            f"{exc.message}; the record fits the {other[0]} hold (hold='auto' lets it choose)",
            fits=other[0],
        ) from None


def _finish(bins, h, chosen, fit, residuals, other, used, warnings, max_relative_std, rivals=()):
    """The checks, the band test and the uncertainty of one hold's fit (``other``: the
    hold the record prefers, see :func:`_other_hold`; ``rivals``: holds that fit as well,
    see :func:`_rival_holds`) -> :class:`FrequencyFit`."""
    kbm, cov, s2, cov_hc, _ = fit
    with np.errstate(all="ignore"):
        _check_physical(kbm, h)
        split = _band_split(bins, fit)
        cover, said = _other_hold(kbm, cov, residuals, chosen, other)
        sd_now = np.maximum(cov, cov_hc) if rivals else cov
        cover_r, said_r = _rival_holds(kbm, np.diag(np.diag(sd_now)), rivals, chosen)
        cover, said = np.maximum(cover, cover_r), said + said_r
        widen, told = _structure(bins, fit, chosen)
    return _result(
        kbm,
        (cov, cov_hc, split, cover, widen),
        chosen,
        residuals,
        bins,
        used,
        warnings + said + told,
        max_relative_std,
    )


_STRUCTURE_REFUSE = 2.0  # chi-square per dof of the structure test beyond which we refuse


def _structure(bins: _Bins, fit, hold: str) -> tuple[float, list[str]]:
    """The residual's regression on the response (:mod:`.modelcheck`): 1 and no warning
    when it is noise; a widening ``sqrt(chi2 / dof)`` with a warning when it fails at
    99.9 %; refused (``EstimationError`` with ``model_error``) past :data:`_STRUCTURE_REFUSE`
    per dof: a model too small for the record is not made right by a wider bar."""
    J, r = fit[4]
    v = _noise_variance(bins, fit[0], r)
    chi2, dof, hz = structure_test(bins.omega, bins.Y, bins.weight, r, v)
    q = chi2_quantile(dof, 3.09)
    if not chi2 > q:
        return 1.0, []
    what = (
        f"the residual of the fit ({hold} hold) follows the response (strongest near "
        f"{hz:.3g} Hz; chi-square {chi2:.3g} for {dof} dof, 99.9 % point {q:.3g})"
    )
    if chi2 > _STRUCTURE_REFUSE * dof:
        exc = EstimationError(
            f"{what}: the record is not that of a linear 1-DOF system (a second mass or mode, "
            "a nonlinear spring, a saturated sensor) or not with this hold; no 1-DOF estimate"
        )
        exc.model_error = True
        raise exc
    widen = math.sqrt(chi2 / dof)
    return widen, [f"{what}: std widened {widen:.3g}x (a model error the 1-DOF fit leaves)"]


def _check_physical(kbm, h: float) -> None:
    k, b, m = kbm
    if not (np.all(np.isfinite(kbm)) and k > 0 and m > 0):
        raise EstimationError(
            f"frequency fit gives non-physical k = {k:.4g} N/m, m = {m:.4g} kg: the record "
            "is not the response of a mass-spring-damper to the measured force"
        )
    fn = math.sqrt(k / m) / (2 * math.pi)
    if fn > 0.5 / h:
        raise EstimationError(
            f"natural frequency {fn:.4g} Hz is above half the sample rate {1 / h:.4g} Hz: "
            "aliased; sample faster"
        )


def _result(kbm, covs, hold, residuals, bins, used, warnings, max_relative_std):
    """Combine the least-squares, sandwich and band-split uncertainties (the largest of
    each, per parameter) into a :class:`FrequencyFit`."""
    cov, cov_hc, (chi2, spread), cover, widen = covs
    sd_ls = np.sqrt(np.maximum(np.diag(cov), 0.0))
    sd = np.maximum(sd_ls, np.sqrt(np.maximum(np.diag(cov_hc), 0.0))) * widen
    sd = np.maximum(sd, cover)  # a forced hold the record rejects (see _other_hold)
    if chi2 > _CHI2_3_999:  # a correctly modelled record passes 999 times in 1000
        wide = np.maximum(sd * math.sqrt(chi2 / 3.0), spread)
        warnings.append(
            f"the lower and upper halves of the excited band disagree (chi-square {chi2:.3g}, "
            f"3 dof, against {_CHI2_3_999:g} at 99.9 %): the record does not follow the model "
            f"with the {hold} hold (another intersample model, a system that is not 1-DOF, "
            f"aliasing); std widened {float(np.max(wide / sd)):.3g}x to cover the difference"
        )
        sd = wide
    with np.errstate(divide="ignore", invalid="ignore"):
        infl = np.where(sd_ls > 0, sd / sd_ls, 1.0)
    if not np.all(np.isfinite(infl)):
        raise EstimationError(
            "frequency fit: the uncertainty cannot be checked on this band (excite a wider one)"
        )
    D = np.diag(infl)
    cov_final = D @ cov @ D
    theta, cov_theta = _to_theta(kbm, cov_final)
    values, std = derived(theta, cov_theta)
    values = {k: float(v) for k, v in values.items()}
    std = {k: float(v) for k, v in std.items()}
    rk, rm = std["stiffness"] / values["stiffness"], std["mass"] / values["mass"]
    if max(rk, rm) > max_relative_std:
        why = "insufficient excitation"
        if chi2 > _CHI2_3_999:
            why = (
                f"the record does not follow the model with the {hold} hold (the halves of "
                f"its band disagree, chi-square {chi2:.3g}; try another hold)"
            )
        raise EstimationError(
            f"{why}: frequency fit relative std of k {100 * rk:.3g} %, of m "
            f"{100 * rm:.3g} % (limit {100 * max_relative_std:g} %)"
        )
    return FrequencyFit(
        values=values,
        std=std,
        covariance=cov_final,
        hold=hold,
        residuals=residuals,
        inflation=tuple(float(v) for v in infl),
        band_hz=(float(bins.omega.min() / (2 * math.pi)), float(bins.omega.max() / (2 * math.pi))),
        bins=int(bins.omega.size),
        samples=int(sum(s.stop - s.start for s in used)),
        segments=len(used),
        warnings=tuple(warnings),
    )
