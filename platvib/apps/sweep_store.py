"""Sweep directories: Parquet parts, the manifest, the lock, and reading the table back.

Each chunk becomes one Parquet part file ``part-NNNNNN.parquet``, written under a temporary
name (a dot file, ignored by readers), flushed, ``fsync``-ed and renamed when complete.
``_manifest.json`` holds the model, its content hash, the arguments, the version and the
chunk list. A run holds an exclusive ``flock`` on ``DIR/.lock`` (released by the kernel even
on SIGKILL): a second run in the same directory is refused.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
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
    "plan_identity",
    "read_manifest",
    "read_sweep",
    "write_part",
]

MANIFEST = "_manifest.json"
FORMAT = "platvib-sweep"
#: 2: every part carries its sweep identity and column checksums (``platvib.part``).
FORMAT_VERSION = 2
#: Key of a part's Parquet metadata with its chunk, sweep and checksums.
PART_META = b"platvib.part"
#: Lock file held by the run that writes a sweep directory.
LOCK = ".lock"


def part_name(index: int) -> str:
    """File name of a chunk's part.

    Args:
        index: The chunk's index (0-based).
    """
    return f"part-{index:06d}.parquet"


def write_part(table, out: str, index: int, identity: str | None = None) -> int:
    """Write a chunk's table as its part file atomically (temporary name, then rename).

    The part's Parquet metadata (key ``platvib.part``) records its chunk index, its rows,
    the identity of its sweep (:func:`_sweep_identity`) and a SHA-256 of every column's
    values: :func:`_check_part` verifies them on resume and on read.

    Args:
        table: The chunk's ``pyarrow.Table``.
        out: The sweep directory.
        index: The chunk index.
        identity: The sweep's identity (default: none recorded; such a part never verifies).

    Returns:
        The rows written.
    """
    import pyarrow.parquet as pq

    meta = {
        "index": int(index),
        "rows": int(table.num_rows),
        "sweep": identity,
        "sha256": {name: _column_digest(table.column(name)) for name in table.column_names},
    }
    table = table.replace_schema_metadata({PART_META: json.dumps(meta, sort_keys=True)})
    final = Path(out) / part_name(index)
    from platvib.fileio import atomic_write

    with atomic_write(final, "wb", field="out") as fh:  # synced, then renamed: never cut
        pq.write_table(table, fh)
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

    Args:
        out: The sweep directory.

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
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        what = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise DataError(f"not a platvib sweep manifest (format {what!r})", file=str(path))
    _check_manifest_types(doc, path)
    return doc


#: The manifest's fields and the JSON types they must have (checked when it is read: a
#: hand-edited field of the wrong type is refused by name, never an AttributeError later).
_MANIFEST_TYPES: dict[str, tuple[type, ...]] = {
    "format_version": (int,),
    "platvib_version": (str,),
    "model": (str,),
    "model_argument": (str,),
    "model_source": (str, type(None)),
    "model_sha256": (str,),
    "arguments": (dict,),
    "columns": (list,),
    "joint_units": (dict,),
    "points": (int,),
    "chunk_size": (int,),
    "n_chunks": (int,),
    "complete": (bool,),
    "chunks": (list,),
}
_JSON_NAMES = {
    int: "an integer",
    str: "a string",
    dict: "an object",
    list: "a list",
    bool: "true or false",
    type(None): "null",
}


def _check_manifest_types(doc: dict, path: Path) -> None:
    """Refuse a manifest whose fields have the wrong JSON types (the message names the field)."""

    def bad(field: str, want: str) -> DataError:
        return DataError(f"unreadable manifest: must be {want}", file=str(path), field=field)

    for key in ("arguments", "points", "chunk_size", "n_chunks"):
        if key not in doc:
            raise bad(key, f"present ({_JSON_NAMES[_MANIFEST_TYPES[key][0]]})")
    for key, types in _MANIFEST_TYPES.items():
        if key not in doc:
            continue
        value = doc[key]
        ok = isinstance(value, types) and not (bool not in types and isinstance(value, bool))
        if not ok:
            raise bad(key, " or ".join(_JSON_NAMES[t] for t in types))
    if doc["points"] < 0 or doc["n_chunks"] < 0 or doc["chunk_size"] < 1:
        raise bad("chunk_size" if doc["chunk_size"] < 1 else "points", "a positive integer")
    if not all(isinstance(c, str) for c in doc.get("columns", [])):
        raise bad("columns", "a list of strings")
    units = doc.get("joint_units", {})
    if not all(isinstance(k, str) and v in ("rad", "m") for k, v in units.items()):
        raise bad("joint_units", 'an object of "rad" or "m"')
    for i, chunk in enumerate(doc.get("chunks", [])):
        if not isinstance(chunk, dict) or not all(
            isinstance(chunk.get(k), int) and not isinstance(chunk.get(k), bool)
            for k in ("index", "start", "rows")
        ):
            raise bad(f"chunks[{i}]", "an object of integers index, start, rows")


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


def _sweep_identity(arguments: dict, model_sha256: str | None) -> str:
    """SHA-256 of what defines a sweep's table: its arguments and its model's contents.

    Computed alike from a plan (:func:`plan_identity`) and from a manifest, so that a part
    can be matched to the directory's sweep without the plan.

    Args:
        arguments: The sweep's arguments as the manifest records them.
        model_sha256: The model's content hash (``sweep_plan.model_hash``), or None.
    """
    doc = {"arguments": json.loads(json.dumps(arguments)), "model_sha256": model_sha256}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


_IDENTITY: dict[int, tuple[SweepPlan, str]] = {}


def plan_identity(plan: SweepPlan) -> str:
    """:func:`_sweep_identity` of a plan (computed once per plan and process).

    Args:
        plan: The sweep plan.
    """
    hit = _IDENTITY.get(id(plan))
    if hit is None or hit[0] is not plan:
        _IDENTITY.clear()
        hit = _IDENTITY[id(plan)] = (plan, _sweep_identity(plan.arguments(), model_hash(plan.spec)))
    return hit[1]


def _column_digest(column) -> str:
    """SHA-256 of a column's values (dtype and bytes)."""
    import numpy as np

    values = np.ascontiguousarray(column.to_numpy())
    digest = hashlib.sha256(str(values.dtype).encode())
    if values.dtype == object:  # nulls in a numeric column: never what a writer wrote
        digest.update(repr(values.tolist()).encode())
    else:
        digest.update(values.tobytes())
    return digest.hexdigest()


def _check_part(
    path: Path, index: int, rows: int, identity: str, columns: Sequence[str] | None = None
):
    """Read a part file and verify it: its chunk, its sweep, its rows, its column checksums.

    Args:
        path: The part file.
        index: The chunk it must hold.
        rows: The rows that chunk has.
        identity: The directory's sweep (:func:`_sweep_identity`).
        columns: Read and verify only these columns (default all).

    Returns:
        ``(table, None)`` for a good part (a ``pyarrow.Table``, metadata dropped), else
        ``(None, reason)``.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path, columns=None if columns is None else list(columns))
    except (OSError, pa.ArrowException, ValueError) as exc:
        first = str(exc).strip().splitlines()[0][:100] if str(exc).strip() else type(exc).__name__
        return None, f"unreadable Parquet: {first}"
    raw = (table.schema.metadata or {}).get(PART_META)
    try:
        meta = json.loads(raw) if raw is not None else None
    except ValueError:
        meta = None
    if not isinstance(meta, dict) or not isinstance(meta.get("sha256"), dict):
        return None, "no platvib checksum (not written by this sweep)"
    if meta.get("sweep") != identity:
        return None, "written by another sweep (other seed, arguments or model)"
    if meta.get("index") != index:
        return None, f"holds chunk {meta.get('index')!r}, not chunk {index}"
    if table.num_rows != rows or meta.get("rows") != rows:
        return None, f"{table.num_rows} rows, not {rows}"
    for name in table.column_names:
        if meta["sha256"].get(name) != _column_digest(table.column(name)):
            return None, f"column {name!r} does not match its checksum (changed bytes)"
    return table.replace_schema_metadata(None), None


def _stray_files(out: Path, n_chunks: int) -> list[Path]:
    """Parquet files in a sweep directory that are not one of its parts.

    ``pandas.read_parquet(DIR)`` would read them as rows of the table.
    """
    parts = _part_files(out)
    mine = {p for i, p in parts.items() if i < n_chunks and p.name == part_name(i)}
    return sorted(p for p in out.glob("*.parquet") if p not in mine and p.name[0] not in "._")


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
        plan: With a plan, a part counts only if it verifies (:func:`_check_part`: it reads,
            holds its chunk of this sweep with the chunk's rows, and every column matches
            the checksum written with it). Part files beyond the plan's chunks are strays.
        remove_bad: Delete the parts that do not count and the stray parts, so that they are
            computed again (only by the run that holds the directory's lock).
        quiet: Do not say on stderr which parts were deleted.
    """
    parts = _part_files(out)
    if plan is None:
        return set(parts)
    identity = plan_identity(plan)
    done = set()
    for i, path in sorted(parts.items()):
        if i >= plan.n_chunks or path.name != part_name(i):
            reason = f"a stray part: this sweep has chunks 0 to {plan.n_chunks - 1}"
        else:
            start, stop = plan.chunk_bounds(i)
            reason = _check_part(path, i, stop - start, identity)[1]
        if reason is None:
            done.add(i)
        elif remove_bad:
            path.unlink(missing_ok=True)
            if not quiet:
                print(
                    f"platvib: {path}: damaged part ({reason}): deleted, computing it again",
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
    from platvib.fileio import atomic_write

    with atomic_write(out / MANIFEST, "w", field="out") as fh:
        fh.write(json.dumps(doc, indent=1))


def _prepare_dir(plan: SweepPlan, out: Path, resume: bool, quiet: bool = False) -> set[int]:
    """Check (or create) the output directory; the chunks already done.

    Called while holding the directory's lock (see :func:`_lock_dir`): it deletes the
    temporaries of killed writers and the damaged parts.
    """
    visible = [p for p in out.iterdir() if not p.name.startswith(".")] if out.is_dir() else []
    if out.exists() and not out.is_dir():
        raise ArgumentError("exists and is not a directory", file=str(out), field="out")
    if (out / MANIFEST).is_file():
        doc = read_manifest(out)
        new = _manifest(plan, (), False)
        if doc.get("model") != new["model"]:
            raise ArgumentError(
                f"holds a sweep of model {doc.get('model')!r}, not of {new['model']!r}: "
                "choose another directory",
                file=str(out),
                field="out",
            )
        old_args = doc.get("arguments", {})
        for key, value in new["arguments"].items():
            if json.loads(json.dumps(value)) != old_args.get(key):
                raise ArgumentError(
                    f"holds a sweep with different arguments ({key}: {old_args.get(key)!r} there, "
                    f"{value!r} now): choose another directory",
                    file=str(out),
                    field="out",
                )
        if doc.get("model_sha256") != new["model_sha256"]:
            raise ArgumentError(
                f"holds a sweep of another version of model {new['model']!r} (the model's "
                "contents differ): choose another directory",
                file=str(out),
                field="out",
            )
        done = done_chunks(out, plan, remove_bad=resume, quiet=quiet)
        stray = _stray_files(out, plan.n_chunks)
        if stray and resume:
            raise ArgumentError(
                f"holds Parquet files that are not parts of this sweep ({stray[0].name}"
                f"{', ...' if len(stray) > 1 else ''}): remove them, then resume=True",
                file=str(out),
                field="out",
            )
        if not resume:
            raise ArgumentError(
                f"holds this sweep already ({len(done)} of {plan.n_chunks} chunks done): pass "
                "resume=True to continue it, or choose another directory",
                file=str(out),
                field="out",
            )
        for tmp in out.glob(".part-*.tmp"):  # left by a killed writer
            tmp.unlink(missing_ok=True)
        return done
    if visible:
        raise ArgumentError(
            f"is not empty and holds no sweep (no {MANIFEST}): choose a new or empty directory",
            file=str(out),
            field="out",
        )
    out.mkdir(parents=True, exist_ok=True)
    _write_manifest(out, _manifest(plan, (), False))
    return set()


class _lock_dir:
    """Hold an exclusive lock on ``DIR/.lock`` (``flock``; the kernel drops it if we die).

    A second run in the same directory is refused. The lock file is removed on release only
    if this run created it: a ``.lock`` that was there before (the user's own file, or one a
    killed run left) is locked and left as it was.
    """

    def __init__(self, out: Path):
        self.out = out
        self.path = out / LOCK
        self.fd = None
        self.created = False

    def _open(self) -> tuple[int, bool]:
        try:
            return os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644), True
        except FileExistsError:
            pass
        try:
            return os.open(self.path, os.O_RDONLY), False
        except FileNotFoundError:  # removed between the two opens: try again
            return -1, False

    def __enter__(self):
        import fcntl

        self.out.mkdir(parents=True, exist_ok=True)
        while True:
            fd, created = self._open()
            if fd < 0:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise ArgumentError(
                    "another sweep is running in this directory", file=str(self.out), field="out"
                ) from None
            try:  # the holder before us may have removed the file after we opened it
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd, self.created = fd, created
                return self
            os.close(fd)

    def __exit__(self, *exc) -> None:
        try:
            if self.created:
                self.path.unlink(missing_ok=True)
        finally:
            os.close(self.fd)  # releases the lock
            self.fd = None


# --------------------------------------------------------------------------- reading


def read_sweep(out: str | os.PathLike, columns: Sequence[str] | None = None):
    """The table of a sweep directory as a pandas DataFrame, ordered by ``point``.

    Every part is verified as it is read (:func:`_check_part`): a damaged, foreign or stray
    part is refused, never read into the table.

    Args:
        out: The sweep directory.
        columns: Only these columns (default all).

    Raises:
        DataError: not a sweep directory, no part written yet, a damaged, foreign or stray
            part, an unknown column.
    """
    import pyarrow as pa

    doc = read_manifest(out)
    out = Path(out)
    if doc.get("format_version") != FORMAT_VERSION:
        raise DataError(
            f"written as format {doc.get('format_version')!r}, not {FORMAT_VERSION} (parts "
            "without checksums): run the sweep again into a new directory",
            file=str(out),
        )
    known = doc.get("columns", [])
    for name in columns or ():
        if name not in known:
            raise DataError(f"no column {name!r} (columns: {', '.join(known)})", file=str(out))
    n_chunks, size, total = doc["n_chunks"], doc["chunk_size"], doc["points"]
    stray = _stray_files(out, n_chunks)
    if stray:
        raise DataError(
            f"{len(stray)} Parquet file(s) that are not parts of this sweep of {n_chunks} "
            f"chunks ({stray[0].name}{', ...' if len(stray) > 1 else ''}): remove them",
            file=str(out),
        )
    parts = _part_files(out)
    if not parts:
        raise DataError("the sweep has no part file yet", file=str(out))
    identity = _sweep_identity(doc.get("arguments", {}), doc.get("model_sha256"))
    cols = None if columns is None else list(dict.fromkeys(["point", *columns]))
    tables = []
    for i, path in sorted(parts.items()):
        table, reason = _check_part(path, i, min(size, total - i * size), identity, cols)
        if reason is not None:
            raise DataError(
                f"damaged part file ({reason}): run the sweep again with resume=True to compute "
                "it again",
                file=str(path),
            )
        tables.append(table)
    return pa.concat_tables(tables).to_pandas().sort_values("point", ignore_index=True)
