"""The true maximum of ``|H|`` over a band, refined from a grid with the model itself.

A grid's largest sample is not the peak: a resonance between two samples reads low. Every
local maximum of the grid that is within a factor :data:`CANDIDATE_RATIO` of the row's
largest sample (the endpoints included) is bracketed by its two neighbours and refined by
a golden-section search in ``ln f`` that evaluates the response with the model (a direct
solve at the new frequency); the largest refined value is the row's peak. A maximum that
sits at the first or last frequency of the band (the response still rising there) is
flagged as a band edge: it is not a resonance.

Which peaks can be missed: a resonance whose grid samples all read below half of the largest
sample. On a log grid of ratio ``r`` between samples a mode of damping ratio ``zeta`` reads
at least ``1 / sqrt(1 + (ln(r) / (2 zeta))^2)`` of its peak, so that needs
``zeta < ln(r) / (2 sqrt(3))`` (0.0067 on 200 points over 1-100 Hz).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["CANDIDATE_RATIO", "PeakSet", "refine_peaks"]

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
