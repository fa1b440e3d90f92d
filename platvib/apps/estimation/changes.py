"""A change of k, b or m inside a record, found by frequency fits of consecutive windows.

A whole-record fit of a system whose stiffness steps half way answers a blend of the two
values, with an error bar that says nothing of it. Here the record is cut into
:data:`WINDOWS` consecutive windows (at least :data:`WINDOW_MIN` samples each), each fitted
alone (:func:`~platvib.apps.estimation.frequency.frequency_fit`, the hold of the whole
record, no limit on the std; halved twice where a window is too short for its excitation,
such as a chirp's). For each of ``k, b, m`` the window estimates are tested for
one step: the chi-square of a constant against the best split into a before and an after
group (the window the step falls in, a blend, belongs to neither). A drop of more than
:data:`THRESHOLD` (a 10-sigma step, searched over every split) is a change; the records
before and after that window are then fitted whole, and the time of the change is placed
inside its window where the blended window's value lies between the two (a fit of a
window is close to the time-weighted mean of its two parts). A step needs two windows with
an estimate on each side (a single short window can be biased beyond its std, as the end of
a chirp's band is); where the windows are too short for the excitation (a chirp) the last
resort is the two halves of the record, which place a step only at the middle (the answer
after it is then a blend if the step is not there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.apps.estimation.frequency import MIN_SEGMENT, FrequencyFit, frequency_fit
from platvib.errors import EstimationError

__all__ = [
    "MIN_RELATIVE_STEP",
    "THRESHOLD",
    "WINDOWS",
    "WINDOW_MIN",
    "ChangePoint",
    "find_change",
]

#: Windows the record is cut into for the test (fewer when the record is short).
WINDOWS = 16
#: Fewest samples of a window.
WINDOW_MIN = 2 * MIN_SEGMENT
#: Drop of chi-square (one parameter) that makes a change: 10 sigma. A window's own std
#: does not cover every model error of its narrow piece of band (the end of a chirp's band:
#: 3-6 sigma seen on constant records), so a 5-sigma step would be found where there is none;
#: a 20 % step in k is a drop of 1e4 and more.
THRESHOLD = 100.0
_TESTED = ("stiffness", "damping", "mass")
#: Smallest step reported, relative to the parameter: narrow windows of a constant record
#: disagree beyond their std by their band's model error (measured: 5e-5 of k on the stiff
#: demo chirp, 1.1e-3 on a DAC-held chirp from 0 to 0.4 f_s, each a 10-sigma "change"), so a
#: step must also be larger than this to be a change (a 20 % step is 40 times larger).
MIN_RELATIVE_STEP = {"stiffness": 0.005, "damping": 0.05, "mass": 0.005}


@dataclass(frozen=True, eq=False)
class ChangePoint:
    """A step of the parameters inside a record.

    Attributes:
        time_s: Estimated time of the change [s].
        window_s: The window it lies in (start, end) [s]; the whole record where only its
            halves tell the step (the time is then the middle, the answers before and
            after are those of the halves).
        before: Fit of the record before that window (None where it is too short).
        after: Fit of the record after it.
        parameters: The parameters whose step was detected.
        chi2: Drop of chi-square of the detected step, by parameter.
    """

    time_s: float
    window_s: tuple[float, float]
    before: FrequencyFit | None
    after: FrequencyFit
    parameters: tuple[str, ...]
    chi2: dict

    def to_dict(self) -> dict:
        """The JSON entry of ``change_points``."""

        def vals(ff):
            if ff is None:
                return None
            d = {n: float(v) for n, v in ff.values.items()}
            d["std"] = {n: float(v) for n, v in ff.std.items()}
            return d

        return {
            "time_s": float(self.time_s),
            "window_s": [float(v) for v in self.window_s],
            "parameters": list(self.parameters),
            "before": vals(self.before),
            "after": vals(self.after),
        }


def _best_split(v: np.ndarray, s: np.ndarray, side: int) -> tuple[float, tuple[int, int]]:
    """The chi-square drop of the best one-step model and the windows ``(a, b)`` it lies
    between (``a == b``: at an edge; else window ``a``, a blend, is left out); windows
    without an estimate (NaN) are left out, ``side`` with an estimate are needed on each side
    (one narrow window can be biased beyond its std: a piece of a chirp's band)."""
    ok = np.isfinite(v) & np.isfinite(s)
    w = np.where(ok, 1.0 / np.where(ok, s, 1.0) ** 2, 0.0)
    v = np.where(ok, v, 0.0)

    def chi2(idx):
        idx = idx[ok[idx]]
        if idx.size == 0:
            return 0.0
        mean = np.sum(w[idx] * v[idx]) / np.sum(w[idx])
        return float(np.sum(w[idx] * (v[idx] - mean) ** 2))

    best, at = 0.0, (-1, -1)
    n = v.size
    # a step inside window j (a blend, left out), or at the edge e between two windows
    splits = [(j, j + 1) for j in range(1, n - 1)] + [(e, e) for e in range(1, n)]
    for a, b in splits:
        lo, hi = np.arange(a), np.arange(b, n)
        if ok[lo].sum() < side or ok[hi].sum() < side:
            continue
        drop = chi2(np.concatenate([lo, hi])) - chi2(lo) - chi2(hi)
        if drop > best:
            best, at = drop, (a, b)
    return best, at


def _windows(t, f, y, edges, hold, limit):
    """Estimates and std of ``k, b, m`` in each window (NaN where a window cannot be
    fitted: too few excited bins, as in a short piece of a chirp)."""
    vals = np.full((edges.size - 1, len(_TESTED)), np.nan)
    stds = np.full_like(vals, np.nan)
    with np.errstate(all="ignore"):
        for w, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
            try:
                ff = frequency_fit(t[a:b], f[a:b], y[a:b], hold=hold, max_relative_std=math.inf)
            except (EstimationError, np.linalg.LinAlgError, ValueError):
                continue  # this window alone cannot be fitted: left out
            vals[w] = [ff.values[n] for n in _TESTED]
            stds[w] = [ff.std[n] for n in _TESTED]
    bad = ~(np.isfinite(stds) & (stds > 0) & np.isfinite(vals))
    with np.errstate(all="ignore"):  # a window that does not determine k and m alone
        rel = stds[:, [0, 2]] / np.abs(vals[:, [0, 2]])
    bad |= ~np.all(rel < limit, axis=1)[:, None]
    vals[bad], stds[bad] = np.nan, np.nan
    return vals, stds


def _step(v: np.ndarray, s: np.ndarray, at: tuple[int, int]) -> float:
    """The relative size of the step between the windows before ``at[0]`` and from
    ``at[1]`` on (their std-weighted means), 0 when a side has no estimate."""
    ok = np.isfinite(v) & np.isfinite(s) & (s > 0)
    sides = []
    for idx in (np.arange(at[0]), np.arange(at[1], v.size)):
        idx = idx[ok[idx]]
        if idx.size == 0:
            return 0.0
        w = 1.0 / s[idx] ** 2
        sides.append(float(np.sum(w * v[idx]) / np.sum(w)))
    scale = max(abs(sides[0]), abs(sides[1]))
    return abs(sides[1] - sides[0]) / scale if scale > 0 else 0.0


def _confirmed(before, after, name: str) -> bool:
    """Whether the fits before and after the step differ in ``name`` by more than
    :data:`MIN_RELATIVE_STEP` and by more than 5 of their combined std: one narrow window
    biased beyond its own std (a piece of a chirp's band, 19 sigma on the stiff demo) can make
    the windows' step look real when the two sides' fits agree."""
    a, b = after.values[name], before.values[name]
    sa, sb = after.std[name], before.std[name]
    step = abs(a - b)
    scale = max(abs(a), abs(b))
    return step > MIN_RELATIVE_STEP[name] * scale and step > 5.0 * math.hypot(sa, sb)


def find_change(t, f, y, *, hold: str, max_relative_std: float) -> ChangePoint | None:
    """One change of ``k, b`` or ``m`` in the record, or None (module docstring).

    Args:
        t: Sample times [s].
        f: Force [N].
        y: Position [m].
        hold: The intersample model of the whole record's fit.
        max_relative_std: Limit on the std of ``k`` and ``m`` of the fits before and after.

    Returns:
        The change, or None when there is none (or the record is too short to tell).

    Raises:
        EstimationError: a change is found but the record after it cannot be fitted.
    """
    t, f, y = (np.asarray(a, dtype=float) for a in (t, f, y))
    for n_win in (WINDOWS, WINDOWS // 2, WINDOWS // 4, 2):
        n_win = min(n_win, t.size // WINDOW_MIN)
        if n_win < 2:
            return None
        edges = np.linspace(0, t.size, n_win + 1).astype(int)
        vals, stds = _windows(t, f, y, edges, hold, max_relative_std)
        found, at = {}, []
        for i, name in enumerate(_TESTED):
            drop, j = _best_split(vals[:, i], stds[:, i], 1 if n_win == 2 else 2)
            if drop > THRESHOLD and _step(vals[:, i], stds[:, i], j) > MIN_RELATIVE_STEP[name]:
                found[name] = drop
                at.append((drop, j))
        if found:
            break
    else:
        return None
    wa, wb = max(at)[1]
    a, b = edges[wa], edges[wb]
    before = None
    if a >= MIN_SEGMENT:
        try:
            before = frequency_fit(t[:a], f[:a], y[:a], hold=hold, max_relative_std=math.inf)
        except (EstimationError, np.linalg.LinAlgError, ValueError):
            before = None
    after = frequency_fit(t[b:], f[b:], y[b:], hold=hold, max_relative_std=max_relative_std)
    if before is not None:  # confirmed by the fits of the two sides, or no change
        found = {n: d for n, d in found.items() if _confirmed(before, after, n)}
        if not found:
            return None
    name = max(found, key=found.get)
    i = _TESTED.index(name)
    kb = before.values[name] if before is not None else np.nan
    if a == b:
        frac = 1.0
    else:
        ka, kw = after.values[name], vals[wa, i]
        frac = (ka - kw) / (ka - kb)  # share of the window before the step
        frac = min(max(frac, 0.0), 1.0) if np.isfinite(frac) else 0.5
    if n_win == 2:  # the halves differ: where the step falls is not resolved
        window = (float(t[0]), float(t[-1]))
    elif a == b:  # at the edge of two windows: between their samples
        window = (float(t[a - 1]), float(t[a]))
    else:
        window = (float(t[a]), float(t[b - 1]))
    time = window[0] + frac * (window[1] - window[0])
    return ChangePoint(time, window, before, after, tuple(found), found)
