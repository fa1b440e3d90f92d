"""Writing the user's files without ever damaging them (the base layer: imports nothing heavy).

Every file platvib writes goes through :func:`atomic_write`: the text is written to a
temporary beside the target (created exclusively, with an unguessable name: a symlink planted
in a shared directory is never followed), flushed to the disk, then renamed over the target
in one step. Whatever happens before the rename (a full disk, an error, Ctrl-C), the previous
file is left as it was and no temporary remains.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from platvib.errors import PlatvibError

__all__ = ["WriteError", "atomic_write"]


class WriteError(PlatvibError, OSError):
    """A file cannot be written (the message names it and why); the old file is intact."""


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def atomic_write(
    path: str | os.PathLike,
    mode: str = "w",
    *,
    encoding: str | None = "utf-8",
    newline: str | None = None,
    field: str | None = None,
) -> Iterator[IO[Any]]:
    """Write ``path`` through a temporary beside it, renamed over it once complete.

    Args:
        path: The file to write (its directory is created if missing).
        mode: ``"w"`` (text) or ``"wb"`` (bytes).
        encoding: Text encoding (text mode only).
        newline: As :func:`open`'s (text mode only; ``""`` for the csv module).
        field: The flag or parameter that named the file, for the error message.

    Yields:
        The open temporary (its ``name`` is the temporary's path, e.g. to check what was
        written before it replaces the target).

    Raises:
        WriteError: the file cannot be written (full disk, no permission, a directory in the
            way); the target is left untouched and the temporary removed.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write: mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    tmp: str | None = None
    try:
        directory = path.parent
        if not directory.exists():
            directory.mkdir(parents=True, exist_ok=True)
        if path.is_dir():
            raise IsADirectoryError(21, "is a directory", str(path))
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
        # mkstemp makes 0600: keep the old file's permissions, else what open() would give
        try:
            perms = os.stat(path).st_mode & 0o7777
        except FileNotFoundError:
            perms = _umask_mode()
        os.fchmod(fd, perms)
        kwargs = {} if "b" in mode else {"encoding": encoding, "newline": newline}
        with os.fdopen(fd, mode, **kwargs) as fh:
            fh.path = Path(tmp)
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        if isinstance(exc, PlatvibError):
            raise
        why = exc.strerror or str(exc)
        raise WriteError(f"cannot write: {why}", file=str(path), field=field) from exc
    finally:  # any exception, KeyboardInterrupt included: no temporary is left behind
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
