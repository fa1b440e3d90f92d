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
#: Most local maxima refined per row (the largest ones).
MAX_CANDIDATES = 4
#: Width of the final bracket in ln f (a frequency to 1e-6; |H| then to about 1e-9).
LOG_TOLERANCE = 1e-6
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
    pad = np.full((m.shape[0], 1), -np.inf)
    left = np.concatenate([pad, m[:, :-1]], axis=1)
    right = np.concatenate([m[:, 1:], pad], axis=1)
    top = m.max(axis=1, keepdims=True)
    keep = (m >= left) & (m >= right) & (m >= CANDIDATE_RATIO * top) & (top > 0)
    # the largest MAX_CANDIDATES per row
    score = np.where(keep, m, -np.inf)
    order = np.argsort(-score, axis=1)[:, :MAX_CANDIDATES]
    rows = np.repeat(np.arange(m.shape[0]), order.shape[1])
    cols = order.ravel()
    ok = np.isfinite(score[rows, cols])
    rows, cols = rows[ok], cols[ok]
    missing = np.setdiff1d(np.arange(m.shape[0]), rows)  # all-zero rows: the argmax
    rows = np.concatenate([rows, missing])
    cols = np.concatenate([cols, np.argmax(m[missing], axis=1)])
    return rows, cols


def refine_peaks(
    evaluate: Callable[[np.ndarray, np.ndarray], np.ndarray],
    frequency_hz: np.ndarray,
    magnitude: np.ndarray,
) -> PeakSet:
    """The true peak of every row from its grid samples and the model.

    Args:
        evaluate: ``evaluate(rows, frequency_hz)`` -> complex responses of the given rows at
            the given frequencies (1-D arrays of one length) [Hz].
        frequency_hz: Ascending grid spanning the band [Hz], shape ``(F,)``.
        magnitude: ``|H|`` on the grid, shape ``(rows, F)``.

    Returns:
        Per row: the peak value, its frequency and whether it sits at a band edge.
    """
    freq = np.asarray(frequency_hz, dtype=float)
    mag = np.atleast_2d(np.asarray(magnitude, dtype=float))
    n_rows, n_f = mag.shape
    rows, cols = _candidates(mag)
    best_v = mag[rows, cols].copy()
    best_x = np.log(freq[cols])
    if n_f > 1:
        x = np.log(freq)
        lo, hi = x[np.maximum(cols - 1, 0)], x[np.minimum(cols + 1, n_f - 1)]

        def f(points: np.ndarray) -> np.ndarray:
            return np.abs(evaluate(rows, np.exp(points)))

        c = hi - _GOLDEN * (hi - lo)
        d = lo + _GOLDEN * (hi - lo)
        fc, fd = f(c), f(d)
        width = max(float(np.max(hi - lo)), 1e-300)
        steps = math.ceil(math.log(LOG_TOLERANCE / width) / math.log(_GOLDEN))
        for _ in range(max(steps, 0)):
            left = fc >= fd  # the maximum is in [lo, d]
            hi = np.where(left, d, hi)
            lo = np.where(left, lo, c)
            new = np.where(left, hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo))
            fn = f(new)
            c, fc, d, fd = (
                np.where(left, new, d),
                np.where(left, fn, fd),
                np.where(left, c, new),
                np.where(left, fc, fn),
            )
            for xs, fs in ((c, fc), (d, fd)):
                better = fs > best_v
                best_v = np.where(better, fs, best_v)
                best_x = np.where(better, xs, best_x)
    # per row: the largest of its refined candidates
    order = np.lexsort((-best_v, rows))
    _, first = np.unique(rows[order], return_index=True)
    j = order[first]  # every row has a candidate
    value = best_v[j]
    peak_f = np.exp(best_x[j])
    edge = (np.isclose(peak_f, freq[0], rtol=1e-12) | np.isclose(peak_f, freq[-1], rtol=1e-12)) & (
        value > 0
    )
    return PeakSet(value=value, frequency_hz=peak_f, at_band_edge=edge)
