"""The package's sources, read and parsed once per test process (the static checks share them).

Six test modules read every file of the package (the architecture's import graph, one home per
rule, flags in messages, warning categories, sizes, ``__all__``); each used to read and parse
all of them again, about 12 s of the fast test set. Here a file is read, parsed and blanked
(comments and strings) once per process, keyed by its path and modification time, so a file
the test itself writes (the checkers' planted cases) is read afresh.
"""

from __future__ import annotations

import ast
import functools
import io
import tokenize
from pathlib import Path

__all__ = ["blanked", "code_only", "parsed", "source"]


@functools.cache
def _read(path: str, mtime_ns: int) -> str:
    return Path(path).read_text(encoding="utf-8")


@functools.cache
def _parse(path: str, mtime_ns: int) -> ast.Module:
    return ast.parse(_read(path, mtime_ns), filename=path)


@functools.cache
def _blank(path: str, mtime_ns: int) -> str:
    return code_only(_read(path, mtime_ns))


def _key(path: Path | str) -> tuple[str, int]:
    p = Path(path)
    return str(p), p.stat().st_mtime_ns


def source(path: Path | str) -> str:
    """The text of a file (cached)."""
    return _read(*_key(path))


def parsed(path: Path | str) -> ast.Module:
    """The parsed module of a file (cached: read it, do not change it)."""
    return _parse(*_key(path))


def blanked(path: Path | str) -> str:
    """:func:`code_only` of a file (cached)."""
    return _blank(*_key(path))


def code_only(text: str) -> str:
    """The source with comments and strings blanked (line numbers and columns kept).

    Each comment or string token is replaced by spaces, its newlines kept, on the line
    offsets of the text (slices, not a pass over every character).
    """
    lines = io.StringIO(text).readlines()  # the lines tokenize counts
    starts = [0]
    for line in lines:
        starts.append(starts[-1] + len(line))
    pieces, done = [], 0
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type not in (tokenize.COMMENT, tokenize.STRING):
            continue
        (r0, c0), (r1, c1) = tok.start, tok.end
        lo, hi = starts[r0 - 1] + c0, starts[r1 - 1] + c1
        pieces.append(text[done:lo])
        pieces.append("".join(ch if ch == "\n" else " " for ch in text[lo:hi]))
        done = hi
    pieces.append(text[done:])
    return "".join(pieces)
