"""Measured records for modal analysis: reading (strictly) and checking before any fit.

A record is a CSV with a header: a time column [s] and one column per channel (forces [N],
responses [any unit]). It is read by :mod:`platvib.csvread` (plain decimals only: no
``nan``). :func:`check_record` refuses, with one line naming the file and the channel: a
channel named twice, a missing column, a non-finite value, time not increasing or not
evenly sampled, a record too short for the band, a constant channel, a clipped channel
(a run of samples stuck at its extreme), and a force that does not excite the band.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal

from platvib.errors import DataError

__all__ = ["Record", "check_record", "read_record"]


@dataclass(frozen=True, eq=False)
class Record:
    """A checked record.

    Attributes:
        fs: Sample rate [Hz].
        inputs: Forces (n_in, n) [N], or None (output only).
        outputs: Responses (n_out, n).
        input_names: Their column names.
        output_names: Their column names.
        source: The file, for messages.
    """

    fs: float
    inputs: np.ndarray | None
    outputs: np.ndarray
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    source: str = ""


def read_record(
    path: str | Path, outputs, inputs=(), time: str = "t", band_hz=None, per_hit: bool = False
) -> Record:
    """Read and check a record CSV.

    Args:
        path: The CSV file.
        outputs: Response column names.
        inputs: Force column names (empty: output only).
        time: The time column [s].
        band_hz: The analysis band ``(lo, hi)`` [Hz] for the checks (None: 0 to 0.4 fs).
        per_hit: A hammer record: clipping is judged per hit (the hit is rejected), not here.

    Raises:
        DataError: see the module docstring.
    """
    from platvib.csvread import read_table

    shown = str(path)
    names = [time, *inputs, *outputs]
    seen = set()
    for n in names:
        if n in seen:
            raise DataError(f"channel {n!r} is named twice", file=shown, field=f"column {n!r}")
        seen.add(n)

    def select(header):
        missing = [n for n in names if n not in header]
        if missing:
            raise DataError(
                f"missing column {missing[0]!r} (columns: {', '.join(header)})",
                file=shown,
                field=f"column {missing[0]!r}",
            )
        return [list(header).index(n) for n in names]

    table = read_table(path, select)
    data = table.data.T
    t = data[0]
    n_in = len(inputs)
    return check_record(
        t,
        data[1 : 1 + n_in] if n_in else None,
        data[1 + n_in :],
        tuple(inputs),
        tuple(outputs),
        band_hz=band_hz,
        source=shown,
        per_hit=per_hit,
    )


#: The largest magnitude a channel may hold (products of two over 1e8 samples stay finite).
MAX_ABS_VALUE = 1e100


def _clipped(x: np.ndarray) -> bool:
    """Samples stuck at the channel's maximum or minimum: a run of 3, or 0.1 % of all."""
    for v in (x.max(), x.min()):
        at = np.r_[False, x == v, False]
        edges = np.flatnonzero(np.diff(at.astype(np.int8)))
        longest = int(np.max(edges[1::2] - edges[::2])) if edges.size else 0
        if longest >= 3 or at.sum() >= max(5, 1e-3 * x.size):
            return True
    return False


def _check_values(t, chans, names, source: str) -> None:
    """Every value finite, and no channel past :data:`MAX_ABS_VALUE`."""
    for name, c in zip(["time", *names], [t, *chans]):
        if not np.all(np.isfinite(c)):
            raise DataError("a value is not finite (NaN or inf)", file=source, field=name)
        if name != "time" and c.size and np.max(np.abs(c)) > MAX_ABS_VALUE:
            raise DataError(
                f"a value of {np.max(np.abs(c)):.3g} is beyond {MAX_ABS_VALUE:.0e}: no "
                "measurement (its correlations would overflow)",
                file=source,
                field=name,
            )


def _check_band(band_hz, fs: float, duration: float, source: str) -> tuple[float, float]:
    """The band (default 0 to 0.4 fs), inside Nyquist, and a record long enough for it."""
    lo, hi = band_hz if band_hz is not None else (0.0, 0.4 * fs)
    if not 0 <= lo < hi <= fs / 2:  # before the force's spectrum is taken on it
        raise DataError(
            f"band {lo:g}-{hi:g} Hz is not inside 0-{fs / 2:.4g} Hz (Nyquist) of the record",
            file=source,
        )
    need = max(100.0 / max(lo, 1e-9) if lo > 0 else 0.0, 4096 / fs)
    need = min(need, 2000.0)
    if duration < need:
        raise DataError(
            f"record too short: {duration:.3g} s; the band from {lo:g} Hz needs at least "
            f"{need:.3g} s (100 periods of its lowest frequency)",
            file=source,
        )
    return lo, hi


def check_record(
    t,
    inputs,
    outputs,
    input_names,
    output_names,
    *,
    band_hz=None,
    source: str = "",
    per_hit: bool = False,
) -> Record:
    """Check arrays as a record (see the module docstring).

    Args:
        t: Time [s] (n,).
        inputs: Forces (n_in, n), or None.
        outputs: Responses (n_out, n).
        input_names: Names of the inputs.
        output_names: Names of the outputs.
        band_hz: The analysis band [Hz] (None: 0 to 0.4 fs).
        source: The file, for messages.
        per_hit: A hammer record: clipping is left to the per-hit check.
    """
    t = np.asarray(t, float)
    y = np.atleast_2d(np.asarray(outputs, float))
    x = None if inputs is None else np.atleast_2d(np.asarray(inputs, float))
    names = [*input_names, *output_names]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise DataError(f"channel {dup!r} is named twice", file=source)
    chans = ([] if x is None else list(x)) + list(y)
    _check_values(t, chans, names, source)
    if t.size < 16:
        raise DataError(f"record too short: {t.size} samples", file=source)
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise DataError(f"time does not increase at sample {k + 1}", file=source, field="time")
    step = float(np.median(dt))
    if np.max(np.abs(dt - step)) > 0.01 * step:
        raise DataError("time is not evenly sampled (jitter over 1 %)", file=source, field="time")
    fs = 1.0 / step
    lo, hi = _check_band(band_hz, fs, t[-1] - t[0], source)
    for name, c in zip(names, chans):
        if np.ptp(c) <= 1e-12 * max(1.0, float(np.max(np.abs(c)))):
            raise DataError("channel is constant: nothing was measured", file=source, field=name)
        if not per_hit and _clipped(c):
            raise DataError(
                "channel is clipped (samples stuck at its extreme): the sensor or its "
                "amplifier saturated",
                file=source,
                field=name,
            )
    if x is not None:
        nper = min(x.shape[1], int(8 * fs / max(lo, 1.0)) if lo > 0 else 4096)
        f, p = signal.welch(x, fs=fs, nperseg=min(nper, x.shape[1]))
        band = (f >= lo) & (f <= hi)
        for name, pk in zip(input_names, p):
            if band.sum() and np.quantile(pk[band], 0.05) < 1e-5 * pk.max():
                weak = f[band][pk[band] < 1e-5 * pk.max()]
                raise DataError(
                    f"the force does not excite the band {lo:g}-{hi:g} Hz (its spectrum is "
                    f"1e5 below its peak at {weak.min():.3g}-{weak.max():.3g} Hz)",
                    file=source,
                    field=name,
                )
    return Record(fs, x, y, tuple(input_names), tuple(output_names), source)
