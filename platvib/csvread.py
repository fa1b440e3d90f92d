"""One strict reader of numeric CSV tables (the base layer: every CSV loader uses it).

The format:

- UTF-8 text, an optional UTF-8 byte-order mark, a header row, then one row per record;
  blank lines are skipped, line numbers in messages are those of the file.
- Numbers are plain decimals: an optional sign, ASCII digits with an optional decimal point,
  an optional exponent (``-1.5``, ``.5``, ``2e-3``, ``1E+06``). Nothing else: no ``1_000``,
  no Arabic-Indic or full-width digits, no ``nan``/``inf``, no hexadecimal, no thousands
  separators (Python's ``float()`` accepts most of these; this reader does not).
- A field longer than the ``csv`` module's limit is refused with one line, as is a file with
  more than ``max_rows`` data rows: the row cap is stated up front and the file is streamed,
  so the refusal comes when the cap is passed, not after the whole file has been read.
- The file is read once.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from platvib.errors import DataError

__all__ = ["DEFAULT_MAX_ROWS", "Table", "parse_number", "read_table"]

#: Row cap of :func:`read_table` unless a caller states its own.
DEFAULT_MAX_ROWS = 1_000_000

_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z", re.ASCII)
_BLANK = " \t"


def parse_number(text: str) -> float:
    """A plain decimal number, or ValueError (see the module docstring for the format).

    Args:
        text: The field.
    """
    s = text.strip(_BLANK)
    if not _NUMBER.match(s):
        raise ValueError(f"{text!r} is not a plain decimal number")
    return float(s)


@dataclass(frozen=True, eq=False)
class Table:
    """The selected columns of a CSV table.

    Attributes:
        header: The header's names, stripped of blanks.
        columns: Indices into ``header`` of the columns read, in the order of ``data``.
        data: The numbers, rows x selected columns.
        lines: The file line of every row (1-based).
    """

    header: tuple[str, ...]
    columns: tuple[int, ...]
    data: np.ndarray
    lines: np.ndarray

    def column(self, name: str) -> np.ndarray:
        """The values of one selected column.

        Args:
            name: Its header name.
        """
        return self.data[:, self.columns.index(self.header.index(name))]


def _rows(fh, shown: str):
    """Non-blank rows of a CSV stream with their line numbers (csv errors as DataError)."""
    reader = csv.reader(fh)
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            text = str(exc)
            if "field larger than field limit" in text:
                text = f"a field is longer than {csv.field_size_limit()} characters"
            raise DataError(
                f"line {reader.line_num}: not a readable CSV row ({text})", file=shown
            ) from None
        if row and any(c.strip(_BLANK) for c in row):
            yield reader.line_num, row


def read_table(
    path: str | Path,
    select: Callable[[Sequence[str]], Sequence[int]],
    *,
    max_rows: int = DEFAULT_MAX_ROWS,
) -> Table:
    """Read the columns ``select(header)`` of a CSV file with a header, strictly.

    Args:
        path: The CSV file.
        select: Given the header names (stripped), the indices of the columns to read; it
            raises :class:`DataError` itself when a column it needs is missing.
        max_rows: Most data rows accepted; a longer file is refused as soon as row
            ``max_rows + 1`` is reached.

    Returns:
        The header and the selected columns as floats.

    Raises:
        DataError: unreadable or non-UTF-8 file, empty file, a field that is not a plain
            decimal number (naming its line and column), a row too short, a field over the
            csv module's length limit, more than ``max_rows`` rows.
    """
    shown = str(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            return _read(fh, shown, select, max_rows)
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}", file=shown) from None
    except UnicodeDecodeError as exc:
        raise DataError(
            f"not a UTF-8 text CSV file (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})",
            file=shown,
        ) from None


def _read(fh, shown: str, select, max_rows: int) -> Table:
    rows = _rows(fh, shown)
    first = next(rows, None)
    if first is None:
        raise DataError("empty file (a header row is expected)", file=shown)
    header = tuple(h.strip(_BLANK) for h in first[1])
    cols = tuple(int(c) for c in select(header))
    need = max(cols) + 1 if cols else 0
    chunk = 65536
    data = np.empty((chunk, len(cols)))
    lines = np.empty(chunk, dtype=np.int64)
    n = 0
    match = _NUMBER.match
    for lineno, row in rows:
        if n >= max_rows:
            raise DataError(
                f"more than {max_rows:,} data rows (line {lineno}); this reader accepts at most "
                f"{max_rows:,}: split or decimate the record",
                file=shown,
            )
        if n == data.shape[0]:
            data = np.concatenate([data, np.empty_like(data)])
            lines = np.concatenate([lines, np.empty_like(lines)])
        if len(row) < need:
            raise DataError(
                f"line {lineno}: {len(row)} fields, the header has {len(header)}", file=shown
            )
        for j, c in enumerate(cols):
            s = row[c].strip(_BLANK)
            if not match(s):
                raise DataError(
                    f"line {lineno}: {row[c]!r} is not a plain decimal number",
                    file=shown,
                    field=f"column {header[c]!r}",
                )
            data[n, j] = float(s)
        lines[n] = lineno
        n += 1
    return Table(header=header, columns=cols, data=data[:n].copy(), lines=lines[:n].copy())
