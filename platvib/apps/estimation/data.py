"""Measured records: validation, the CSV loader, the excitation check."""

from __future__ import annotations

import numpy as np

from platvib.csvread import read_table
from platvib.errors import DataError

#: Fewest samples a data set must have.
MIN_SAMPLES = 50


# ---------------------------------------------------------------------------- data
def check_data(
    t, f, y, *, file: str | None = None, names=("t", "f", "y"), first_line: int | None = None
):
    """Validate measured data; returns float arrays ``(t, f, y)``.

    Args:
        t: Time [s].
        f: Force [N].
        y: Position [m].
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
    _check_scales(arrays, dt, file, names)
    return tuple(arrays)


#: Sample intervals [s] and magnitudes of force [N] and position [m] the estimators resolve
#: (squares and products of these stay far inside double precision).
DT_RANGE = (1e-9, 1e6)
VALUE_RANGE = (1e-100, 1e100)


def _check_scales(arrays, dt, file, names) -> None:
    """Refuse sample intervals and magnitudes outside :data:`DT_RANGE` / :data:`VALUE_RANGE`."""
    h = float(np.median(dt))
    if not DT_RANGE[0] <= h <= DT_RANGE[1]:
        raise DataError(
            f"median sample interval {h:.3g} s is outside {DT_RANGE[0]:g}..{DT_RANGE[1]:g} s "
            "(is the column in seconds?)",
            file=file,
            field=f"column {names[0]!r}",
        )
    tmax = float(np.max(np.abs(arrays[0])))
    if tmax > 1e12 * h:
        raise DataError(
            f"times reach {tmax:.3g} s with a sample interval of {h:.3g} s: double precision "
            "does not resolve the steps (subtract the start time)",
            file=file,
            field=f"column {names[0]!r}",
        )
    for name, a in zip(names[1:], arrays[1:]):
        big = float(np.max(np.abs(a)))
        if big > VALUE_RANGE[1] or 0.0 < big < VALUE_RANGE[0]:
            raise DataError(
                f"largest magnitude {big:.3g} is outside {VALUE_RANGE[0]:g}..{VALUE_RANGE[1]:g} "
                "(SI units are expected: N and m)",
                file=file,
                field=f"column {name!r}",
            )


#: Most data rows :func:`load_csv` reads (about 500 s at 1 kHz; the EKF runs at some 10^4 to
#: 10^5 samples per second, so this bounds a run to under a minute).
MAX_ROWS = 500_000


def load_csv(path, *, time: str = "t", force: str = "f", position: str = "y", max_rows=MAX_ROWS):
    """Read a CSV with a header (strictly, :mod:`platvib.csvread`); returns ``(t, f, y)``.

    Args:
        path: The CSV file.
        time: Column name of time [s].
        force: Column name of force [N].
        position: Column name of position [m].
        max_rows: Most data rows accepted (default :data:`MAX_ROWS`).

    Raises:
        DataError: the file cannot be read, a column is missing, a value is not a plain
            decimal number, too many rows, or :func:`check_data` fails.
    """
    shown = str(path)

    def select(header):
        cols = []
        for role, name in (("time", time), ("force", force), ("position", position)):
            if name not in header:
                raise DataError(
                    f"missing {role} column {name!r} (columns: {', '.join(header)}; "
                    f"rename with --{role})",
                    file=shown,
                    field=f"column {name!r}",
                )
            cols.append(header.index(name))
        return cols

    table = read_table(path, select, max_rows=max_rows)
    lines = table.lines
    contiguous = lines.size > 0 and int(lines[-1] - lines[0]) == lines.size - 1
    return check_data(
        table.data[:, 0],
        table.data[:, 1],
        table.data[:, 2],
        file=shown,
        names=(time, force, position),
        first_line=int(lines[0]) if contiguous else None,
    )


def excitation_problem(t, f, y) -> str | None:
    """Why these data cannot separate k, b and m, or None if they might.

    Checks: constant position (``y = y' = 0``: unobservable), constant force (nothing
    separates the mass), and a force with a single spectral line (a pure sine gives one
    complex ratio ``1/(k - m w^2 + j b w)``: two equations for three unknowns).

    Args:
        t: Time [s].
        f: Force [N].
        y: Position [m].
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


__all__ = ["MAX_ROWS", "MIN_SAMPLES", "check_data", "excitation_problem", "load_csv"]


def _rail(a: np.ndarray) -> tuple[int, float, str] | None:
    """The samples piled at one extreme of a channel (a saturated sensor), or None.

    A clipped channel holds many samples at exactly its largest (or smallest) value and
    few just inside it; a quantised one holds about as many at its extreme code as at the
    next ones, and a binary or few-level force (a PRBS) has no values in between at all.
    """
    levels = np.unique(a)
    if levels.size < 50:
        return None  # a few-level signal (PRBS, coarse steps): no rail to tell
    span = float(levels[-1] - levels[0])
    q = float(np.min(np.diff(levels)))
    tol = 1e-9 * span
    width = max(0.02 * span, 3.0 * q)
    for end, word in ((levels[-1], "largest"), (levels[0], "smallest")):
        at = int(np.count_nonzero(np.abs(a - end) <= tol))
        inside = int(np.count_nonzero((np.abs(a - end) > tol) & (np.abs(a - end) <= width)))
        if at >= 10 and at >= 1e-3 * a.size and at > 2 * inside:
            return at, float(end), word
    return None


#: A sample this many times the channel's median absolute deviation is a spike, not data.
SPIKE_RATIO = 1e6


def _spike(a: np.ndarray) -> tuple[int, float] | None:
    """The sample farthest from the channel's median, when it is :data:`SPIKE_RATIO` times
    the median absolute deviation or more (and that ratio), else None."""
    dev = np.abs(a - np.median(a))
    mad = float(np.median(dev))
    i = int(np.argmax(dev))
    if mad > 0 and dev[i] >= SPIKE_RATIO * mad:
        return i, float(dev[i] / mad)
    return None


def clipping_problem(f, y, names=("t", "f", "y")) -> str | None:
    """Why the record's force or position looks saturated (clipped), or None.

    Args:
        f: Force [N].
        y: Position [m].
        names: Column names, for messages.
    """
    for name, a in ((names[2], y), (names[1], f)):
        a = np.asarray(a, dtype=float)
        spike = _spike(a)
        if spike is not None:  # before the rail test: a spike makes the rest look railed
            i, ratio = spike
            return (
                f"column {name!r}: sample {i} holds {a[i]:.6g}, {ratio:.2g} times the channel's "
                "typical deviation from its median (a spike or a unit error); remove it"
            )
        rail = _rail(a)
        if rail is not None:
            at, end, word = rail
            return (
                f"column {name!r} is clipped: {at} samples ({100 * at / a.size:.2g} %) sit at "
                f"its {word} value {end:.6g} with few just inside it (a saturated sensor or "
                "amplifier); a fit of the clipped record would be wrong"
            )
    return None
