"""Measured records: validation, the CSV loader, the excitation check."""

from __future__ import annotations

import numpy as np

from platvib.errors import DataError

#: Fewest samples a data set must have.
MIN_SAMPLES = 50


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


__all__ = ["MIN_SAMPLES", "check_data", "excitation_problem", "load_csv"]
