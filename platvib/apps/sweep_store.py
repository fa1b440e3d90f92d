"""Sweep directories: Parquet parts, the manifest, the lock, and reading the table back.

Each chunk becomes one Parquet part file ``part-NNNNNN.parquet``, written under a temporary
name (a dot file, ignored by readers), flushed, ``fsync``-ed and renamed when complete.
``_manifest.json`` holds the model, its content hash, the arguments, the version and the
chunk list. A run holds an exclusive ``flock`` on ``DIR/.lock`` (released by the kernel even
on SIGKILL): a second run in the same directory is refused.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

from platvib.apps.sweep_plan import SweepPlan, model_hash
from platvib.errors import ArgumentError, DataError

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "LOCK",
    "MANIFEST",
    "done_chunks",
    "part_name",
    "read_manifest",
    "read_sweep",
    "write_part",
]

MANIFEST = "_manifest.json"
FORMAT = "platvib-sweep"
FORMAT_VERSION = 1
#: Lock file held by the run that writes a sweep directory.
LOCK = ".lock"


def part_name(index: int) -> str:
    """File name of a chunk's part."""
    return f"part-{index:06d}.parquet"


def write_part(table, out: str, index: int) -> int:
    """Write a chunk's table as its part file atomically (temporary name, then rename).

    Returns:
        The rows written.
    """
    import pyarrow.parquet as pq

    final = Path(out) / part_name(index)
    tmp = Path(out) / f".{part_name(index)}.{os.getpid()}.{time.monotonic_ns()}.tmp"
    with open(tmp, "wb") as fh:  # on disk before the rename: no truncated part after a crash
        pq.write_table(table, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, final)
    _fsync_dir(Path(out))
    return table.num_rows


def _fsync_dir(path: Path) -> None:
    """Make a rename in ``path`` durable (where the system allows it)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# --------------------------------------------------------------------------- directory


def read_manifest(out: str | os.PathLike) -> dict:
    """The manifest of a sweep directory.

    Raises:
        DataError: no sweep there, or an unreadable manifest.
    """
    path = Path(out) / MANIFEST
    if not path.is_file():
        raise DataError(f"not a sweep directory (no {MANIFEST})", file=str(out))
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DataError(f"unreadable manifest: {exc}", file=str(path)) from None
    if doc.get("format") != FORMAT:
        raise DataError(
            f"not a platvib sweep manifest (format {doc.get('format')!r})", file=str(path)
        )
    return doc


def _part_files(out: str | os.PathLike) -> dict[int, Path]:
    """The part files of a directory by chunk index (by name only)."""
    parts = {}
    for p in Path(out).glob("part-*.parquet"):
        stem = p.name[len("part-") : -len(".parquet")]
        if stem.isdigit():
            parts[int(stem)] = p
    return parts


def _part_rows(path: Path) -> int | None:
    """Rows of a part file by its Parquet footer (None: unreadable, e.g. truncated)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_metadata(path).num_rows
    except (OSError, pa.ArrowException, ValueError):
        return None


def done_chunks(
    out: str | os.PathLike,
    plan: SweepPlan | None = None,
    *,
    remove_bad: bool = False,
    quiet: bool = False,
) -> set[int]:
    """Indices of the chunks whose part files are there.

    Args:
        out: The sweep directory.
        plan: With a plan, a part counts only if its Parquet footer reads and holds the
            chunk's number of rows (a truncated or corrupt part does not count).
        remove_bad: Delete the parts that do not count, so that they are computed again (only
            by the run that holds the directory's lock).
        quiet: Do not say on stderr which parts were deleted.
    """
    parts = _part_files(out)
    if plan is None:
        return set(parts)
    done = set()
    for i, path in sorted(parts.items()):
        if i >= plan.n_chunks:
            continue
        start, stop = plan.chunk_bounds(i)
        rows = _part_rows(path)
        if rows == stop - start:
            done.add(i)
        elif remove_bad:
            path.unlink(missing_ok=True)
            if not quiet:
                what = "unreadable" if rows is None else f"{rows} rows, not {stop - start}"
                print(
                    f"platvib: {path}: damaged part ({what}): deleted, computing it again",
                    file=sys.stderr,
                )
    return done


def _manifest(plan: SweepPlan, done: Iterable[int], complete: bool) -> dict:
    from platvib import __version__

    spec = plan.spec
    chunks = []
    for i in sorted(done):
        start, stop = plan.chunk_bounds(i)
        chunks.append({"index": i, "file": part_name(i), "start": start, "rows": stop - start})
    units = {j.name: ("rad" if j.joint == "revolute" else "m") for j in spec.joints}
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "platvib_version": __version__,
        "model": spec.name,
        "model_argument": plan.model,
        "model_source": spec.source,
        "model_sha256": model_hash(spec),
        "arguments": plan.arguments(),
        "columns": plan.columns(),
        "joint_units": units,
        "points": plan.total,
        "chunk_size": plan.chunk_size,
        "n_chunks": plan.n_chunks,
        "complete": complete,
        "chunks": chunks,
    }


def _write_manifest(out: Path, doc: dict) -> None:
    tmp = out / f".{MANIFEST}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(doc, indent=1))
    os.replace(tmp, out / MANIFEST)


def _prepare_dir(plan: SweepPlan, out: Path, resume: bool, quiet: bool = False) -> set[int]:
    """Check (or create) the output directory; the chunks already done.

    Called while holding the directory's lock (see :func:`_lock_dir`): it deletes the
    temporaries of killed writers and the damaged parts.
    """
    visible = [p for p in out.iterdir() if not p.name.startswith(".")] if out.is_dir() else []
    if out.exists() and not out.is_dir():
        raise ArgumentError("exists and is not a directory", file=str(out), field="--out")
    if (out / MANIFEST).is_file():
        doc = read_manifest(out)
        new = _manifest(plan, (), False)
        if doc.get("model") != new["model"]:
            raise ArgumentError(
                f"holds a sweep of model {doc.get('model')!r}, not of {new['model']!r}: "
                "choose another --out",
                file=str(out),
                field="--out",
            )
        old_args = doc.get("arguments", {})
        for key, value in new["arguments"].items():
            if json.loads(json.dumps(value)) != old_args.get(key):
                raise ArgumentError(
                    f"holds a sweep with different arguments ({key}: {old_args.get(key)!r} there, "
                    f"{value!r} now): choose another --out",
                    file=str(out),
                    field="--out",
                )
        if doc.get("model_sha256") != new["model_sha256"]:
            raise ArgumentError(
                f"holds a sweep of another version of model {new['model']!r} (the model's "
                "contents differ): choose another --out",
                file=str(out),
                field="--out",
            )
        done = done_chunks(out, plan, remove_bad=resume, quiet=quiet)
        if not resume:
            raise ArgumentError(
                f"holds this sweep already ({len(done)} of {plan.n_chunks} chunks done): pass "
                "--resume to continue it, or choose another --out",
                file=str(out),
                field="--out",
            )
        for tmp in out.glob(".part-*.tmp"):  # left by a killed writer
            tmp.unlink(missing_ok=True)
        return done
    if visible:
        raise ArgumentError(
            f"is not empty and holds no sweep (no {MANIFEST}): choose a new or empty directory",
            file=str(out),
            field="--out",
        )
    out.mkdir(parents=True, exist_ok=True)
    _write_manifest(out, _manifest(plan, (), False))
    return set()


class _lock_dir:
    """Hold an exclusive lock on ``DIR/.lock`` (``flock``; the kernel drops it if we die).

    A second run in the same directory is refused. The lock file is removed on release.
    """

    def __init__(self, out: Path):
        self.out = out
        self.path = out / LOCK
        self.fd = None

    def __enter__(self):
        import fcntl

        self.out.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise ArgumentError(
                    "another sweep is running in this directory", file=str(self.out), field="--out"
                ) from None
            try:  # the holder before us may have removed the file after we opened it
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                return self
            os.close(fd)

    def __exit__(self, *exc) -> None:
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self.fd)  # releases the lock
            self.fd = None


# --------------------------------------------------------------------------- reading


def read_sweep(out: str | os.PathLike, columns: Sequence[str] | None = None):
    """The table of a sweep directory as a pandas DataFrame, ordered by ``point``.

    Args:
        out: The sweep directory.
        columns: Only these columns (default all).

    Raises:
        DataError: not a sweep directory, or no part written yet.
    """
    import pandas as pd
    import pyarrow as pa

    read_manifest(out)
    parts = _part_files(out)
    if not parts:
        raise DataError("the sweep has no part file yet", file=str(out))
    for path in parts.values():
        if _part_rows(path) is None:
            raise DataError(
                "damaged part file (unreadable Parquet): run the sweep again with --resume "
                "to compute it again",
                file=str(path),
            )
    cols = None if columns is None else list(dict.fromkeys(["point", *columns]))
    try:
        table = pd.read_parquet(out, columns=cols)
    except (OSError, pa.ArrowException) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataError(f"unreadable sweep: {first}", file=str(out)) from None
    return table.sort_values("point", ignore_index=True)
