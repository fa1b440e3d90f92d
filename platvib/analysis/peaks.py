"""True peaks of frequency responses: the local maximum of |H| over a band, from the model.

A grid's largest sample is not the peak: on the paper's 1 Hz grid a lightly damped resonance
falls between two samples and reads several per cent low (9 % in the median of random
configurations of the built-in model). Every peak platvib reports comes from here:

- :func:`band_maxima` climbs ``|H(omega)|^2`` by a safeguarded Newton ascent from each damped
  pole's frequency and from both band edges, vectorised over many rows (the batch engine's
  configurations), with the exact response and its first two derivatives given by an
  evaluator: :func:`modal_evaluator` (complex modal superposition ``h + sum c_r/(s - lambda_r)``)
  or :func:`direct_evaluator` (a direct solve of ``(K - omega^2 M + i omega C) x = b``);
- :func:`sampled_peak` brackets every local maximum of an exact response sampled on a grid
  densified around the damped modes (:func:`drawing_grid`) and refines it by a bounded scalar
  search (Brent): the path of :meth:`platvib.analysis.frf.FrequencyResponse.peak`, for any
  input (in-phase, one wheel, a travelling profile);
- :func:`refine_peaks` refines the grid maxima of many rows of an exact response that has
  no derivatives (the isolator search's low-rank evaluators): every local maximum of the
  grid within :data:`CANDIDATE_RATIO` of the row's largest sample is bracketed by its
  neighbours and refined by safeguarded parabolic interpolation in ``ln f``, all rows in one
  array step. It is a rewrite of a bounded scalar search kept for a measured gain:
  ``scipy.optimize.minimize_scalar(method="bounded")`` per candidate gives the same peaks
  but calls the evaluator once per candidate and step instead of once per step
  (``scripts/bench_core.py`` prints the ratio: about 100x on 100 configurations, the same
  peaks to 4e-8);
- :func:`true_peak` is the public entry for a linear model and an output.

A maximum at the band's edge is not a resonance: :class:`Peak` says so (``at_band_edge``),
and :meth:`Peak.describe` writes "rising at 100 Hz" instead of "peak".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from platvib.analysis.linear import LinearModel
from platvib.analysis.modes import damped_eigenvalues
from platvib.analysis.statespace import check_stable, near_real
from platvib.constants import TWO_PI

__all__ = [
    "CANDIDATE_RATIO",
    "Peak",
    "PeakSet",
    "band_maxima",
    "direct_evaluator",
    "drawing_grid",
    "modal_evaluator",
    "mode_frequencies",
    "refine_peaks",
    "sampled_peak",
    "true_peak",
]


#: Relative distance from a band edge under which a maximum counts as "at the edge".
EDGE_RTOL = 1e-9
#: A response at most this fraction of the largest DOF motion times its output row's size
#: (at the modes and the band's edges) is zero to round-off: a decoupled output.
ZERO_RTOL = 1e-12

Evaluator = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Peak:
    """The largest |H| of one response over a band.

    Attributes:
        magnitude: The true maximum of |H| over the band [units of H].
        frequency_hz: Where it is [Hz].
        at_band_edge: True when the maximum is the band's end (the response is still rising
            there: not a resonance).
        band_hz: The band searched ``(fmin, fmax)`` [Hz].
        refined: False when no model was available and the value is a grid sample.
        zero: True when |H| is zero to round-off over the band (at most :data:`ZERO_RTOL` of
            what the output's DOFs move): the output is decoupled from the input, and the
            "maximum" is noise, neither a resonance nor a rising response.
    """

    magnitude: float
    frequency_hz: float
    at_band_edge: bool
    band_hz: tuple[float, float]
    refined: bool = True
    zero: bool = False

    def describe(self, unit: str = "") -> str:
        """``"peak 3.336 at 4.207 Hz"``, or ``"rising at 100 Hz (...)"`` at a band edge.

        Args:
            unit: Unit appended to the magnitude (e.g. ``"m/m"``).
        """
        u = f" {unit}" if unit else ""
        if self.zero:
            return (
                f"zero to round-off (|H| at most {self.magnitude:.2g}{u}): decoupled from the "
                "input here, no peak"
            )
        if self.at_band_edge:
            side = "rising" if self.frequency_hz >= self.band_hz[1] * (1 - 1e-9) else "falling"
            return (
                f"{side} at {self.frequency_hz:.4g} Hz ({self.magnitude:.5g}{u} at the band's "
                "edge: not a resonance)"
            )
        return f"peak {self.magnitude:.5g}{u} at {self.frequency_hz:.4g} Hz"

    def to_dict(self) -> dict:
        """JSON-ready: ``magnitude``, ``frequency_hz``, ``at_band_edge``, ``band_hz``."""
        return {
            "magnitude": float(self.magnitude),
            "frequency_hz": float(self.frequency_hz),
            "at_band_edge": bool(self.at_band_edge),
            "band_hz": [float(self.band_hz[0]), float(self.band_hz[1])],
            "zero": bool(self.zero),
        }


# --------------------------------------------------------------------------- vectorised ascent


def band_maxima(
    evaluate: Evaluator,
    poles: np.ndarray,
    omega_min: float,
    omega_max: float,
    *,
    iterations: int = 8,
    prune_after: int = 2,
    keep: int = 3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The maximum of ``|H|^2`` over ``[omega_min, omega_max]`` for each of N rows.

    Starts: the frequency of every damped pole (``Im lambda``, ``|lambda|`` for a real root),
    clipped to the band, and both band edges. Each start climbs by Newton steps on
    ``f = |H|^2`` inside a trust radius (a quarter of the pole's half-power width to begin,
    shrunk on a step that does not increase f, so f never decreases and stays in the band).
    After ``prune_after`` steps only the ``keep`` highest starts of each row continue.
    Every local maximum of a response of lightly or moderately damped modes lies next to a
    pole's frequency or at an edge, so the best climbed start is the band's maximum.

    Args:
        evaluate: ``w (S, N) -> (f, df/dw, d2f/dw2)``, each ``(S, N)``.
        poles: Damped eigenvalues per row, ``(N, m)`` [1/s] (one member of each pair).
        omega_min: Band start [rad/s].
        omega_max: Band end [rad/s].
        iterations: Newton steps in all.
        prune_after: Steps taken by every start before pruning.
        keep: Starts per row kept after pruning.

    Returns:
        ``(f_max, omega_at, at_edge)``, each ``(N,)``.
    """
    mag = np.abs(poles)
    w_pole = np.where(near_real(poles), mag, np.abs(poles.imag))
    zeta = np.clip(-poles.real / np.maximum(mag, 1e-300), 1e-4, 1.0)
    n_rows = poles.shape[0]
    # a pole outside the band starts at the edge, as the edge's own start does: in-band first
    outside = (w_pole < omega_min) | (w_pole > omega_max)
    order = np.argsort(outside, axis=1, kind="stable")[:, : max(int((~outside).sum(1).max()), 1)]
    w_pole = np.take_along_axis(w_pole, order, axis=1)
    zeta = np.take_along_axis(zeta, order, axis=1)
    starts = np.concatenate(
        (np.clip(w_pole.T, omega_min, omega_max), np.full((2, n_rows), [[omega_min], [omega_max]]))
    )
    radius = np.concatenate(
        (0.25 * zeta.T * np.clip(w_pole.T, omega_min, omega_max), np.full((2, n_rows), np.nan))
    )
    radius[-2:] = 0.05 * starts[-2:]
    w = starts
    f, g, h = evaluate(w)
    for it in range(iterations):
        if it == prune_after and w.shape[0] > keep:
            top = np.argsort(-f, axis=0)[:keep]
            w, f, g, h, radius = (np.take_along_axis(a, top, axis=0) for a in (w, f, g, h, radius))
        newton = h < 0
        step = np.where(newton, -g / np.where(newton, h, 1.0), np.sign(g) * radius)
        step = np.clip(step, -radius, radius)
        w_new = np.clip(w + step, omega_min, omega_max)
        f_new, g_new, h_new = evaluate(w_new)
        # at the top f is flat to rounding: a step that loses no more than rounding is taken
        ok = (f_new >= f) | ((f_new >= f * (1.0 - 1e-13)) & (np.abs(step) <= 1e-7 * w))
        w = np.where(ok, w_new, w)
        f = np.where(ok, f_new, f)
        g = np.where(ok, g_new, g)
        h = np.where(ok, h_new, h)
        radius = np.where(ok, np.where(np.abs(step) >= radius, 2.0 * radius, radius), 0.3 * radius)
    # the top is flat: starts within rounding of the best value may still be 1e-9 away from
    # it in frequency; of those take the one whose Newton step (|f'/f''|) is smallest
    top = f >= f.max(axis=0) * (1.0 - 1e-12)
    with np.errstate(divide="ignore", invalid="ignore"):
        residual = np.where(top, np.abs(g / h), np.inf)
    residual[top & ~np.isfinite(residual)] = 0.0  # an edge (f'' = 0 is not reached inside)
    best = np.argmin(residual, axis=0)
    cols = np.arange(n_rows)
    w_best = w[best, cols]
    edge = (w_best <= omega_min * (1 + EDGE_RTOL)) | (w_best >= omega_max * (1 - EDGE_RTOL))
    return f[best, cols], w_best, edge


def _magnitude_derivatives(hv, h1, h2):
    """``f = |H|^2`` and its first two derivatives from H, H', H''."""
    f = hv.real**2 + hv.imag**2
    g = 2.0 * (hv.real * h1.real + hv.imag * h1.imag)
    h = 2.0 * (h1.real**2 + h1.imag**2 + hv.real * h2.real + hv.imag * h2.imag)
    return f, g, h


def modal_evaluator(h_inf: np.ndarray, lam: np.ndarray, residues: np.ndarray) -> Evaluator:
    """``|H|^2`` and derivatives of ``H(i w) = h_inf + sum_r c_r / (i w - lambda_r)``.

    Pairs of complex conjugate poles are summed in real arithmetic on the upper member only:
    ``c/(s - l) + conj(c)/(s - conj(l)) = (2 Re(c) s - 2 Re(c conj(l))) / (s^2 + p1 s + p0)``
    with ``p0 = |l|^2``, ``p1 = -2 Re(l)``.

    Args:
        h_inf: Direct (high-frequency) term per row, ``(N,)`` (real).
        lam: Poles, ``(N, m)``: either all of them, or only the upper members of pairs when
            the rows hold n complex pairs (then ``residues`` are those of the upper members
            and the conjugates are implied).
        residues: ``c_r``, ``(N, m)``.

    Returns:
        ``w (S, N) -> (f, df/dw, d2f/dw2)``.
    """
    lam_t = np.ascontiguousarray(lam.T)  # (m, N)
    c_t = np.ascontiguousarray(residues.T)
    paired = bool(np.all(lam.imag > 0))
    if paired:  # real quantities of each pair
        a0 = -2.0 * (c_t * lam_t.conj()).real  # numerator: a0 + i w b1
        b1 = 2.0 * c_t.real
        p0 = lam_t.real**2 + lam_t.imag**2
        p1 = -2.0 * lam_t.real

    def evaluate(w: np.ndarray):
        w3 = w[:, None, :]
        if paired:
            # T = N/Q with N = a0 + i b1 w, Q = p0 - w^2 + i p1 w; T' = (N' - T Q')/Q,
            # T'' = -(2 T' Q' + T Q'')/Q with N' = i b1, Q' = -2 w + i p1, Q'' = -2
            q = (p0 - w3 * w3) + 1j * (p1 * w3)
            u = 1.0 / q
            t = (a0 + 1j * (b1 * w3)) * u
            dq = -2.0 * w3 + 1j * p1
            t1 = (1j * b1 - t * dq) * u
            t2 = (2.0 * t - 2.0 * t1 * dq) * u
        else:
            u = 1.0 / (1j * w3 - lam_t)
            t = c_t * u
            t1 = -1j * t * u
            t2 = -2.0 * t * u * u
        hv = h_inf + t.sum(axis=1)
        return _magnitude_derivatives(hv, t1.sum(axis=1), t2.sum(axis=1))

    return evaluate


def direct_evaluator(
    m: np.ndarray,
    c: np.ndarray,
    k: np.ndarray,
    b_m: np.ndarray,
    b_c: np.ndarray,
    b_k: np.ndarray,
    row: np.ndarray,
    direct: np.ndarray,
) -> Evaluator:
    """``|H|^2`` and derivatives by a direct solve, for rows the modal sum does not suit.

    ``D x = f`` with ``D = K - w^2 M + i w C`` and ``f = b_k - w^2 b_m + i w b_c``;
    ``x' = D^-1 (f' - D' x)``, ``x'' = D^-1 (f'' - 2 D' x' - D'' x)``; ``H = row . x + direct``.

    Args:
        m: Mass matrices, ``(N, n, n)``.
        c: Damping matrices, ``(N, n, n)``.
        k: Stiffness matrices, ``(N, n, n)``.
        b_m: Input vectors on x'', ``(N, n)``.
        b_c: Input vectors on x', ``(N, n)``.
        b_k: Input vectors on x, ``(N, n)``.
        row: Output rows, ``(N, n)``.
        direct: Direct terms, ``(N,)``.

    Returns:
        ``w (S, N) -> (f, df/dw, d2f/dw2)``.
    """

    def evaluate(w: np.ndarray):
        ww = w[..., None, None]
        dyn = (k - ww * ww * m) + 1j * ww * c
        d1 = -2.0 * ww * m + 1j * c
        wv = w[..., None]
        rhs = (b_k - wv * wv * b_m) + 1j * wv * b_c
        inv = np.linalg.inv(dyn)
        x = np.einsum("...ij,...j->...i", inv, rhs)
        r1 = (-2.0 * wv * b_m + 1j * b_c) - np.einsum("...ij,...j->...i", d1, x)
        x1 = np.einsum("...ij,...j->...i", inv, r1)
        r2 = -2.0 * b_m - 2.0 * np.einsum("...ij,...j->...i", d1, x1)
        r2 = r2 + 2.0 * np.einsum("...ij,...j->...i", m, x)
        x2 = np.einsum("...ij,...j->...i", inv, r2)
        hv = (row * x).sum(axis=-1) + direct
        return _magnitude_derivatives(hv, (row * x1).sum(axis=-1), (row * x2).sum(axis=-1))

    return evaluate


# --------------------------------------------------------------------------- sampled responses


def drawing_grid(
    fmin_hz: float,
    fmax_hz: float,
    poles: np.ndarray | Sequence[complex] = (),
    points: int = 400,
    *,
    extra_hz: Sequence[float] = (),
) -> np.ndarray:
    """A log-spaced grid densified around every damped mode inside the band [Hz].

    Around a mode of frequency f_d and damping ratio zeta the grid holds points
    ``f_d exp(zeta t)`` for ``t`` from -4 to 4 in steps of 0.1: at most 0.05 zeta from the
    resonance's top, where |H| is within 0.2 % of its maximum.

    Args:
        fmin_hz: Band start [Hz].
        fmax_hz: Band end [Hz].
        poles: Damped eigenvalues [1/s] (``Im >= 0``; real roots add nothing).
        points: Log-spaced points of the base grid.
        extra_hz: Frequencies to include as well (e.g. refined peaks) [Hz].

    Returns:
        Sorted, unique frequencies within ``[fmin_hz, fmax_hz]``, both ends included.
    """
    parts = [np.geomspace(fmin_hz, fmax_hz, points)]
    t = np.arange(-40, 41) * 0.1
    for lam in np.asarray(poles, dtype=complex).ravel():
        mag = abs(lam)
        if near_real(lam) or lam.imag < 0:
            continue
        zeta = min(max(-lam.real / mag, 1e-6), 0.5)
        parts.append(lam.imag / TWO_PI * np.exp(zeta * t))
    parts.append(np.asarray(extra_hz, dtype=float))
    grid = np.unique(np.concatenate(parts))
    return grid[(grid >= fmin_hz) & (grid <= fmax_hz)]


def sampled_peak(
    frequency_hz: np.ndarray, magnitude: np.ndarray, exact: Callable[[float], float] | None
) -> Peak:
    """The largest |H| over the sample's span, every local maximum refined on the exact response.

    Each interior local maximum of the sample is bracketed by its neighbours and refined by a
    bounded scalar search (Brent) of ``exact``; an end sample larger than its neighbour is a
    maximum at the band's edge. The sample must resolve every resonance (a grid from
    :func:`drawing_grid` does), else a peak between two samples may be missed.

    Args:
        frequency_hz: Ascending sample frequencies [Hz].
        magnitude: |H| at them.
        exact: ``f_hz -> |H(f)|`` of the model, or None (then the sample's largest value, with
            ``refined = False``).

    Returns:
        The :class:`Peak`.
    """
    from scipy.optimize import minimize_scalar

    freq = np.asarray(frequency_hz, dtype=float)
    mag = np.asarray(magnitude, dtype=float)
    band = (float(freq[0]), float(freq[-1]))
    i_max = int(np.argmax(mag))
    best = (float(mag[i_max]), float(freq[i_max]))
    if exact is None or freq.size < 3:
        return Peak(*best, i_max in (0, freq.size - 1), band, refined=False)
    inner = np.flatnonzero((mag[1:-1] >= mag[:-2]) & (mag[1:-1] >= mag[2:])) + 1
    for i in inner:
        lo, hi = freq[i - 1], freq[i + 1]
        res = minimize_scalar(
            lambda f: -exact(f), bounds=(lo, hi), method="bounded", options={"xatol": 1e-10 * hi}
        )
        if -res.fun > best[0]:
            best = (float(-res.fun), float(res.x))
    at_edge = best[1] <= band[0] * (1 + EDGE_RTOL) or best[1] >= band[1] * (1 - EDGE_RTOL)
    return Peak(best[0], best[1], bool(at_edge), band)


def mode_frequencies(lin: LinearModel) -> np.ndarray:
    """Damped eigenvalues of a linear model (``Im >= 0``, ascending) [1/s].

    Args:
        lin: The linear model.
    """
    return damped_eigenvalues(lin)


def true_peak(
    lin: LinearModel,
    output: str = "ee_z",
    fmin_hz: float = 1.0,
    fmax_hz: float = 100.0,
) -> Peak:
    """The true maximum of |H| of one output of a linear model over a band.

    Newton ascent (:func:`band_maxima`) on the exact response (a direct solve) from every
    damped pole's frequency and both band edges.

    Args:
        lin: The linear model (in-phase input).
        output: Output name.
        fmin_hz: Band start [Hz].
        fmax_hz: Band end [Hz].

    Returns:
        The :class:`Peak`.

    Raises:
        UnstableError: the configuration is statically unstable (no response exists).
    """
    check_stable(lin)
    rows, direct = lin.output_map([output])
    evaluate = direct_evaluator(
        lin.M[None], lin.C[None], lin.K[None], lin.b_m[None], lin.b_c[None], lin.b_k[None],
        rows, direct,
    )  # fmt: skip
    poles = mode_frequencies(lin)[None]
    f2, w, edge = band_maxima(
        evaluate, poles, TWO_PI * fmin_hz, TWO_PI * fmax_hz, iterations=16, keep=99
    )
    magnitude = float(np.sqrt(f2[0]))
    zero = magnitude <= ZERO_RTOL * _term_scale(lin, rows[0], direct[0], fmin_hz, fmax_hz)
    return Peak(magnitude, float(w[0] / TWO_PI), bool(edge[0]), (fmin_hz, fmax_hz), zero=bool(zero))


def _term_scale(lin: LinearModel, row, direct, fmin_hz: float, fmax_hz: float) -> float:
    """The largest ``sum_j |row_j| max_j |x_j| + |direct|`` at the band's edges and its modes:
    the size round-off in the output is relative to (the solve's error is ~1e-16 of the
    largest DOF's motion, so a decoupled output comes out at that size, not at zero)."""
    modes_hz = np.abs(np.atleast_1d(mode_frequencies(lin))) / TWO_PI
    freqs = [fmin_hz, fmax_hz] + [float(f) for f in modes_hz if fmin_hz < f < fmax_hz]
    scale = 0.0
    for f in freqs:
        w = TWO_PI * float(f)
        dyn = lin.K - w * w * lin.M + 1j * w * lin.C
        rhs = lin.b_k - w * w * lin.b_m + 1j * w * lin.b_c
        x = np.linalg.solve(dyn, rhs)
        term = float(np.sum(np.abs(row))) * float(np.max(np.abs(x), initial=0.0))
        scale = max(scale, term + abs(complex(direct)))
    return scale


# --------------------------------------------------------------------------- grid refinement

#: Grid local maxima refined: those at least this fraction of the row's largest sample.
CANDIDATE_RATIO = 0.5
#: Most local maxima refined per row on average (else the largest ones of each row).
MAX_CANDIDATES = 4
#: Width of the final bracket in ln f (a frequency to 1e-6; |H| then to about 1e-9).
LOG_TOLERANCE = 1e-6
#: Most steps of the parabolic search (it usually stops after 5 to 10).
MAX_STEPS = 40
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True, eq=False)
class PeakSet:
    """True peaks of rows of responses.

    Attributes:
        value: Peak ``|H|`` per row.
        frequency_hz: Its frequency [Hz] per row.
        at_band_edge: Whether the maximum is the first or last frequency of the band.
    """

    value: np.ndarray
    frequency_hz: np.ndarray
    at_band_edge: np.ndarray


def _candidates(magnitude: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the grid local maxima worth refining (largest first per row)."""
    m = magnitude
    keep = np.ones(m.shape, dtype=bool)  # local maxima, the ends against their one neighbour
    keep[:, 1:] &= m[:, 1:] >= m[:, :-1]
    keep[:, :-1] &= m[:, :-1] >= m[:, 1:]
    top = m.max(axis=1, keepdims=True)
    keep &= (m >= CANDIDATE_RATIO * top) & (top > 0)
    rows, cols = np.nonzero(keep)
    if rows.size > MAX_CANDIDATES * m.shape[0]:  # ripples: the largest MAX_CANDIDATES per row
        score = np.where(keep, m, -np.inf)
        order = np.argsort(-score, axis=1)[:, :MAX_CANDIDATES]
        rows = np.repeat(np.arange(m.shape[0]), order.shape[1])
        cols = order.ravel()
        ok = np.isfinite(score[rows, cols])
        rows, cols = rows[ok], cols[ok]
    missing = np.flatnonzero(np.bincount(rows, minlength=m.shape[0]) == 0)  # all-zero rows
    rows = np.concatenate([rows, missing])
    cols = np.concatenate([cols, np.argmax(m[missing], axis=1)])
    return rows, cols


def _parabolic(evaluator, rows: np.ndarray, x: np.ndarray, mag: np.ndarray, cols: np.ndarray):
    """Safeguarded successive parabolic interpolation of every bracket at once.

    Each candidate keeps a bracket ``a <= b <= c`` in ``ln f`` with ``f(b)`` the largest
    value found; a step goes to the vertex of the parabola through the three points, or (a
    degenerate or outside vertex) a golden-section step into the larger half. A candidate
    stops when the vertex is within :data:`LOG_TOLERANCE` of ``b`` or the bracket is that
    narrow. A candidate at the first or last grid point starts with ``b`` on that edge; it
    stays there when the response falls from the edge into the band.

    Args:
        evaluator: See :func:`refine_peaks`.
        rows: Row of each candidate.
        x: ``ln f`` of the grid.
        mag: Grid magnitudes of each candidate's row, ``(P, F)``.
        cols: Grid index of each candidate.

    Returns:
        Best value and its ``ln f`` per candidate.
    """
    take = np.arange(cols.size)
    ia, ic = np.maximum(cols - 1, 0), np.minimum(cols + 1, x.size - 1)
    a, b, c = x[ia], x[cols], x[ic]
    fa, fb, fc = mag[take, ia], mag[take, cols], mag[take, ic]
    edges = (x[0], x[-1])
    act = take[c - a >= LOG_TOLERANCE]
    tiny = 0.25 * LOG_TOLERANCE
    for _ in range(MAX_STEPS):
        if act.size == 0:
            break
        A, B, C, FA, FB, FC = a[act], b[act], c[act], fa[act], fb[act], fc[act]
        ab, cb = B - A, C - B
        num = ab * ab * (FB - FC) - cb * cb * (FB - FA)
        den = ab * (FB - FC) + cb * (FB - FA)
        den = np.where(den == 0.0, np.inf, den)
        vertex = B - 0.5 * num / den
        inside = (vertex > A + tiny) & (vertex < C - tiny)
        step = np.abs(vertex - B)
        keep = ~(inside & (step < LOG_TOLERANCE))  # else the parabola's top is b: done
        ok = inside & (step > tiny)
        new = np.where(
            ok, vertex, np.where(cb > ab, B + (1 - _GOLDEN) * cb, B - (1 - _GOLDEN) * ab)
        )
        act, new = act[keep], new[keep]
        if act.size == 0:
            break
        fn = np.abs(evaluator(rows[act])(np.exp(new)))
        B, FB = b[act], fb[act]
        up, right = fn > FB, new > B
        # a better point becomes b (the old b an end); a worse one becomes an end
        i = act[up & right]
        a[i], fa[i] = b[i], fb[i]
        i = act[up & ~right]
        c[i], fc[i] = b[i], fb[i]
        b[act[up]], fb[act[up]] = new[up], fn[up]
        i, j = act[~up & right], ~up & right
        c[i], fc[i] = new[j], fn[j]
        i, j = act[~up & ~right], ~up & ~right
        a[i], fa[i] = new[j], fn[j]
        on_edge = ((B == edges[0]) | (B == edges[1])) & ~up  # falls from the edge inward
        act = act[(c[act] - a[act] >= LOG_TOLERANCE) & ~on_edge]
    return fb, b


def refine_peaks(
    evaluator: Callable[[np.ndarray], Callable[[np.ndarray], np.ndarray]],
    frequency_hz: np.ndarray,
    magnitude: np.ndarray,
) -> PeakSet:
    """The true peak of every row from its grid samples and the model.

    Args:
        evaluator: ``evaluator(rows)`` -> a function that maps one frequency per entry of
            ``rows`` [Hz] to the complex responses of those rows there (called once per step
            of the search, with the rows still searching).
        frequency_hz: Ascending grid spanning the band [Hz], shape ``(F,)``.
        magnitude: ``|H|`` on the grid, shape ``(rows, F)``.

    Returns:
        Per row: the peak value, its frequency and whether it sits at a band edge.
    """
    freq = np.asarray(frequency_hz, dtype=float)
    mag = np.atleast_2d(np.asarray(magnitude, dtype=float))
    n_f = mag.shape[1]
    rows, cols = _candidates(mag)
    x = np.log(freq)
    best_v, best_x = mag[rows, cols].copy(), x[cols].copy()
    if n_f > 1:
        best_v, best_x = _parabolic(evaluator, rows, x, mag[rows], cols)
    # per row: the largest of its refined candidates
    order = np.lexsort((-best_v, rows))
    _, first = np.unique(rows[order], return_index=True)
    j = order[first]  # every row has a candidate
    value = best_v[j]
    peak_f = np.exp(best_x[j])
    at = best_x[j]
    edge = ((at == x[0]) | (at == x[-1])) & (value > 0)
    return PeakSet(value=value, frequency_hz=peak_f, at_band_edge=edge)


def golden_minimum(
    fun: Callable[[np.ndarray], np.ndarray], shape: tuple[int, ...], iterations: int = 60
):
    """The smallest value of many convex functions of ``t`` in ``[0, 1]`` at once, by golden
    section (60 steps shrink each interval by 3e-13), the ends included.

    ``scipy.optimize.minimize_scalar`` solves one function per call; this steps every element
    of ``shape`` together (the feasibility check's segment-box distances: thousands per pose).

    Args:
        fun: Maps ``t`` of ``shape`` to the values of ``shape``.
        shape: The shape of the batch.
        iterations: Golden-section steps.

    Returns:
        The smallest value found per element.
    """
    a, b = np.zeros(shape), np.ones(shape)
    x1, x2 = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
    f1, f2 = fun(x1), fun(x2)
    for _ in range(iterations):
        left = f1 <= f2  # the minimum is in [a, x2]
        a, b = np.where(left, a, x1), np.where(left, x2, b)
        new = np.where(left, b - _GOLDEN * (b - a), a + _GOLDEN * (b - a))
        fn = fun(new)
        x1, x2, f1, f2 = (
            np.where(left, new, x2),
            np.where(left, x1, new),
            np.where(left, fn, f2),
            np.where(left, f1, fn),
        )
    return np.minimum.reduce([f1, f2, fun(np.zeros(shape)), fun(np.ones(shape))])
