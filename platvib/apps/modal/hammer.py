"""Impact-hammer records: hits, force and exponential windows, per-hit spectra.

A record holds several hits of a hammer (force channel) and the responses. Each hit is
found where the force first exceeds ``threshold`` of its largest value; its record runs
from ``pretrigger_s`` before the hit to just before the next hit (the same length for all).
A hit is rejected, with its reason, when:

- **double hit**: the force rises again above 10 % of the hit's peak after the pulse has
  ended (the hammer bounced): the force is no longer one pulse;
- **overload**: the force or a response reaches ``full_scale`` (if given) or is stuck at its
  extreme for 3 samples (clipped) within the hit's record.

The **force window** keeps the pulse (to twice its width after its end, with a cosine taper)
and zeroes the noise elsewhere. The **exponential window** ``exp(-t / tau)`` (from the hit)
is applied to force and response alike when the response has not decayed by the record's
end (tau chosen so the window ends at 2 %): since ``(h * f) e^(-t/tau) = (h e^(-t/tau)) *
(f e^(-t/tau))``, the windowed FRF is the structure's with every pole moved by ``-1/tau``;
:attr:`HammerSpectra.pole_shift` undoes it exactly. The per-hit FFTs are averaged as H1 by
the modal fit (each hit one average; the jackknife leaves out groups of hits).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from platvib.errors import DataError

__all__ = ["HammerSpectra", "hammer_spectra"]


@dataclass(frozen=True, eq=False)
class HammerSpectra:
    """Per-hit spectra of a hammer record.

    Attributes:
        frequency_hz: The grid [Hz].
        X: Force spectra of the hits kept (n_hits, 1, n_f).
        Y: Response spectra (n_hits, n_out, n_f).
        hit_times_s: Times of the hits kept [s].
        rejected: ``(time [s], reason)`` of every hit rejected.
        tau_s: The exponential window's time constant [s] (inf: none).
        pole_shift: ``1 / tau`` [1/s], added to the real part of the fitted poles.
    """

    frequency_hz: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    hit_times_s: np.ndarray
    rejected: list
    tau_s: float
    pole_shift: float


def _stuck(x: np.ndarray) -> bool:
    for v in (x.max(), x.min()):
        at = np.r_[False, x == v, False]
        e = np.flatnonzero(np.diff(at.astype(np.int8)))
        if e.size and np.max(e[1::2] - e[::2]) >= 3:
            return True
    return False


def _hit(f, y, h, pre, length, full_scale):
    """One hit's force-windowed force, responses and whether they decayed; or why not."""
    a, b = h - pre, h - pre + length
    if a < 0 or b > f.size:
        return "record cut by the file's start or end"
    seg = f[a:b].copy()
    peak_i = int(np.argmax(np.abs(seg)))
    peak = abs(seg[peak_i])
    low = np.flatnonzero(np.abs(seg[peak_i:]) < 0.05 * peak)
    end = peak_i + (int(low[0]) if low.size else 0)
    width = max(end - pre, 1)
    if np.any(np.abs(seg[end + width :]) > 0.1 * peak):
        return "double hit (the force rises again after the pulse)"
    ys = y[:, a:b]
    over = full_scale is not None and np.max(np.abs(seg)) >= 0.99 * full_scale
    if over or _stuck(seg) or any(_stuck(c) for c in ys):
        return "overload (a channel at its range or clipped)"
    fw = np.zeros(length)
    stop = min(length, end + 2 * width)
    fw[:stop] = 1.0
    taper = min(width, length - stop)
    if taper > 0:
        fw[stop : stop + taper] = 0.5 * (1 + np.cos(np.pi * np.arange(taper) / taper))
    env_end = np.max(np.abs(ys[:, -length // 20 :]), axis=1)
    return seg * fw, ys, bool(np.all(env_end < 0.02 * np.max(np.abs(ys), axis=1)))


def hammer_spectra(
    force: np.ndarray,
    responses: np.ndarray,
    fs: float,
    *,
    threshold: float = 0.2,
    pretrigger_s: float = 0.01,
    full_scale: float | None = None,
    exponential: bool | None = None,
) -> HammerSpectra:
    """Find the hits, reject double hits and overloads, window and transform.

    Args:
        force: Hammer force (n,) [N].
        responses: Responses (n_out, n).
        fs: Sample rate [Hz].
        threshold: Hit detection level, a fraction of the largest force.
        pretrigger_s: Record start before the hit [s].
        full_scale: The force channel's range [N] (None: clipping found by stuck samples).
        exponential: Apply the exponential window (None: when the response has not decayed).

    Raises:
        DataError: fewer than two hits, or no hit left after the rejections.
    """
    f = np.asarray(force, float).ravel()
    y = np.atleast_2d(np.asarray(responses, float))
    pre = int(round(pretrigger_s * fs))
    # a pulse: the force above 10 % of the peak; hits are separated by its quiet time
    level = threshold * np.max(np.abs(f))
    above = np.abs(f) > level
    rises = np.flatnonzero(above[1:] & ~above[:-1]) + 1
    # group rises closer than 0.25 s (a bounce belongs to its hit)
    gap = int(0.25 * fs)
    hits = [int(rises[0])] if rises.size else []
    for r in rises[1:]:
        if r - hits[-1] > gap:
            hits.append(int(r))
    if len(hits) < 2:
        raise DataError(f"{len(hits)} hammer hit found: need at least two (one per record)")
    length = int(np.min(np.diff(hits))) - pre - 1
    X, Y, kept, rejected = [], [], [], []
    t = np.arange(length) / fs
    windows = []
    for h in hits:
        got = _hit(f, y, h, pre, length, full_scale)
        if isinstance(got, str):
            rejected.append((h / fs, got))
            continue
        X.append(got[0])
        Y.append(got[1])
        kept.append(h / fs)
        windows.append(got[2])
    if not X:
        raise DataError("no usable hammer hit: " + "; ".join(r for _, r in rejected[:3]))
    X, Y = np.array(X), np.array(Y)
    use_exp = (not all(windows)) if exponential is None else exponential
    tau = np.inf
    if use_exp:
        tau = (length - pre) / fs / np.log(50.0)
        w = np.ones(length)
        w[pre:] = np.exp(-t[: length - pre] / tau)
        X, Y = X * w, Y * w
    Xf = np.fft.rfft(X, axis=-1)[:, None, :] / fs
    Yf = np.fft.rfft(Y, axis=-1) / fs
    freq = np.fft.rfftfreq(length, 1 / fs)
    return HammerSpectra(freq, Xf, Yf, np.array(kept), rejected, float(tau), 1.0 / tau)
