"""Configuration sweeps at scale: grids and samples, chunked Parquet output, resume, workers, Dask.

A sweep is a :class:`SweepPlan` (model variant, configurations, fields, chunking) run chunk by
chunk through the vectorised :class:`platvib.analysis.batch.BatchEngine`. Each chunk becomes one
Parquet part file ``part-NNNNNN.parquet`` in the output directory, written under a temporary
name (a dot file, ignored by readers) and renamed when complete, so that a killed sweep
leaves only whole parts. ``_manifest.json`` holds the model, its content hash, the
arguments, the version and the chunk list; ``pandas.read_parquet(DIR)`` reads the parts as
one table (files starting with ``_`` or ``.`` are skipped by pyarrow).

``resume=True`` continues an interrupted sweep: the parts present are kept and only the
missing chunks are computed. Configurations depend only on the arguments (grid indices, or
the seed and chunk number), so the resumed table equals an uninterrupted run's, row for row.
A directory that holds a sweep of another model or other arguments is refused.

Parts are flushed and ``fsync``-ed before the rename. On resume a part counts only if its
Parquet footer reads and holds the chunk's rows; a damaged part is deleted and computed again.
A run holds an exclusive ``flock`` on ``DIR/.lock`` (released by the kernel even on SIGKILL):
a second run in the same directory is refused. The directory is made absolute before it is
sent to workers; after a Dask run every part must be in it (the workers must share the file
system).

Example:
    >>> from platvib.apps.sweep import sweep
    >>> table = sweep("paper", grid="theta2=-1:1:3,theta3=-1:1:3", rigid=True, fields="f")
    >>> table.shape
    (9, 13)
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from platvib.analysis.batch import FIELDS, column_names, parse_fields
from platvib.errors import ArgumentError, DataError
from platvib.model.spec import ModelSpec

#: Largest number of configurations a sweep runs without ``force=True`` (``--force``).
MAX_POINTS = 10**9
#: Configurations per chunk (one Parquet part) by default.
DEFAULT_CHUNK = 20_000
MANIFEST = "_manifest.json"
FORMAT = "platvib-sweep"
FORMAT_VERSION = 1
KINDS = ("grid", "random", "sobol")
#: Lock file held by the run that writes a sweep directory.
LOCK = ".lock"
#: Time to wait for a Dask scheduler to answer [s].
CONNECT_TIMEOUT_S = 5


# --------------------------------------------------------------------------- plan


@dataclass(frozen=True)
class Axis:
    """One swept joint: ``count`` values from ``low`` to ``high`` (grid) or a sampling range.

    Attributes:
        name: Joint name.
        low: Lowest value [rad or m].
        high: Highest value [rad or m].
        count: Grid points (0 for a sampled joint).
    """

    name: str
    low: float
    high: float
    count: int = 0

    def values(self) -> np.ndarray:
        """The grid values of this axis (all ``count`` of them)."""
        return self.values_at(np.arange(self.count, dtype=np.int64))

    def values_at(self, ix: np.ndarray) -> np.ndarray:
        """The grid values at indices ``ix``, bit for bit those of ``np.linspace``.

        Computes only the values asked for (a chunk's), not the whole axis: an axis of 10^9
        points costs nothing. As ``np.linspace``: ``ix * step + low`` with
        ``step = (high - low) / (count - 1)``, and the last index gives ``high`` exactly.
        """
        ix = np.asarray(ix, dtype=np.int64)
        if self.count == 1:
            return np.full(ix.shape, self.low, dtype=float)
        step = np.subtract(self.high, self.low, dtype=float) / (self.count - 1)
        v = ix.astype(float) * step + self.low
        v[ix == self.count - 1] = self.high
        return v


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep computes, validated when built (see :func:`make_plan`).

    Attributes:
        spec: The model, rigid / gravity-free as analysed.
        model: The model as named by the user (built-in name or path).
        kind: ``grid``, ``random`` (uniform) or ``sobol`` (scrambled Sobol sequence).
        axes: Swept joints (grid axes, or sampled joints with their ranges).
        base_q: Values of every joint; the unswept joints stay here [rad or m].
        samples: Number of configurations of a random or Sobol sweep (0 for a grid).
        seed: Seed of the sampling.
        fields: Field groups (see :data:`platvib.analysis.batch.FIELDS`).
        fmin_hz: Lowest frequency of the peak search [Hz].
        fmax_hz: Highest frequency of the peak search [Hz].
        points: Frequencies of the (linear) peak-search grid.
        chunk_size: Configurations per chunk (one Parquet part).
    """

    spec: ModelSpec
    model: str
    kind: str
    axes: tuple[Axis, ...]
    base_q: tuple[float, ...]
    samples: int = 0
    seed: int = 0
    fields: tuple[str, ...] = FIELDS
    fmin_hz: float = 1.0
    fmax_hz: float = 100.0
    points: int = 100
    chunk_size: int = DEFAULT_CHUNK

    @property
    def total(self) -> int:
        """Number of configurations."""
        if self.kind == "grid":
            return math.prod(a.count for a in self.axes)
        return self.samples

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return -(-self.total // self.chunk_size)

    def chunk_bounds(self, index: int) -> tuple[int, int]:
        """First and one-past-last point index of a chunk."""
        start = index * self.chunk_size
        return start, min(start + self.chunk_size, self.total)

    def frequency_hz(self) -> np.ndarray:
        """The frequency grid of the peak search [Hz]."""
        from platvib.analysis.frf import frequency_grid

        return frequency_grid(self.fmin_hz, self.fmax_hz, self.points)

    def columns(self) -> list[str]:
        """Columns of the table: ``point``, joint values, the fields."""
        return ["point"] + column_names(self.spec, self.fields)

    def configurations(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Point indices and joint values ``(rows, n_joints)`` of a chunk (deterministic)."""
        start, stop = self.chunk_bounds(index)
        points = np.arange(start, stop, dtype=np.int64)
        q = np.tile(np.asarray(self.base_q, dtype=float), (points.size, 1))
        cols = [self.spec.joint_names.index(a.name) for a in self.axes]
        if self.kind == "grid":
            sub = np.unravel_index(points, tuple(a.count for a in self.axes))
            for col, axis, ix in zip(cols, self.axes, sub):
                q[:, col] = axis.values_at(ix)
            return points, q
        low = np.array([a.low for a in self.axes])
        high = np.array([a.high for a in self.axes])
        if self.kind == "random":
            rng = np.random.default_rng([self.seed, index])
            u = rng.random((points.size, len(self.axes)))
        else:
            import warnings

            from scipy.stats import qmc

            engine = qmc.Sobol(d=len(self.axes), scramble=True, seed=self.seed)
            if start:
                engine.fast_forward(start)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # balance warning for n not a power of 2
                u = engine.random(points.size)
        q[:, cols] = low + u * (high - low)
        return points, q

    def arguments(self) -> dict[str, Any]:
        """The arguments that define the table (compared on resume), JSON-ready."""
        return {
            "kind": self.kind,
            "axes": [[a.name, a.low, a.high, a.count] for a in self.axes],
            "base_q": list(self.base_q),
            "samples": self.samples,
            "seed": self.seed if self.kind != "grid" else None,
            "fields": list(self.fields),
            "fmin_hz": self.fmin_hz,
            "fmax_hz": self.fmax_hz,
            "points": self.points,
            "chunk_size": self.chunk_size,
            "variant": self.spec.variant,
            "gravity": self.spec.gravity,
        }


def model_hash(spec: ModelSpec) -> str:
    """SHA-256 of a model's contents (not of its file name): two equal models hash alike."""
    data = dataclasses.asdict(spec)
    data.pop("source", None)
    text = json.dumps(data, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def parse_grid(text: str, spec: ModelSpec) -> tuple[Axis, ...]:
    """Grid axes from ``"theta2=-3.14:3.14:64,theta3=-2:2:64"``.

    Each item is ``JOINT=LOW:HIGH:COUNT`` (``COUNT`` values from LOW to HIGH, both included),
    or ``JOINT=COUNT`` for the joint's whole range (the model's ``range``, default [-pi, pi]).

    Raises:
        ArgumentError: unknown or repeated joint, malformed item, empty range, count < 1.
    """
    axes: list[Axis] = []
    items = [t.strip() for t in str(text).split(",") if t.strip()]
    if not items:
        raise ArgumentError("empty grid (write JOINT=LOW:HIGH:COUNT,...)", field="--grid")
    for item in items:
        name, eq, rest = item.partition("=")
        name = name.strip()
        if not eq:
            raise ArgumentError(
                f"{item!r} is not JOINT=LOW:HIGH:COUNT (e.g. theta2=-3.14:3.14:64)", field="--grid"
            )
        _check_joint(spec, name, "--grid")
        if any(a.name == name for a in axes):
            raise ArgumentError(f"joint {name!r} is given twice", field="--grid")
        parts = rest.split(":")
        try:
            if len(parts) == 1:
                low, high = spec.joint_range(name)
                count = int(parts[0])
            elif len(parts) == 3:
                low, high, count = float(parts[0]), float(parts[1]), int(parts[2])
            else:
                raise ValueError
        except ValueError:
            raise ArgumentError(
                f"{item!r} is not JOINT=LOW:HIGH:COUNT (e.g. theta2=-3.14:3.14:64)", field="--grid"
            ) from None
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ArgumentError(f"{item!r}: bounds must be finite", field="--grid")
        if count < 1:
            raise ArgumentError(f"{item!r}: needs at least 1 point, got {count}", field="--grid")
        if count > 1 and not low < high:
            raise ArgumentError(
                f"{item!r}: empty range (need LOW < HIGH, got {low:g} >= {high:g})", field="--grid"
            )
        axes.append(Axis(name, float(low), float(high) if count > 1 else float(low), count))
    return tuple(axes)


def _check_joint(spec: ModelSpec, name: str, field: str) -> None:
    if name not in spec.joint_names:
        raise ArgumentError(
            f"no joint {name!r} in model {spec.name!r} (joints: {', '.join(spec.joint_names)})",
            field=field,
        )


def make_plan(
    spec: ModelSpec,
    *,
    model: str | None = None,
    grid: str | Sequence[Axis] | None = None,
    samples: int | None = None,
    sobol: bool = False,
    seed: int = 0,
    joints: str | Sequence[str] | None = None,
    q: Sequence[float] | None = None,
    fields: str | Sequence[str] | None = None,
    fmin_hz: float = 1.0,
    fmax_hz: float = 100.0,
    points: int = 100,
    chunk_size: int | None = None,
    force: bool = False,
) -> SweepPlan:
    """Validate sweep arguments into a plan.

    Args:
        spec: The model (already rigid / gravity-free as wanted).
        model: Its name as given by the user (default: the spec's name).
        grid: Grid axes (text as :func:`parse_grid`, or :class:`Axis` objects).
        samples: Number of sampled configurations (instead of ``grid``).
        sobol: Sample by a scrambled Sobol sequence (``scipy.stats.qmc``) instead of uniformly.
        seed: Seed of the sampling.
        joints: Joints to sample (default all), comma-separated or a sequence.
        q: Values of every joint; unswept joints stay here (default: the model's ``default``).
        fields: Field groups, e.g. ``"f,peak"`` (default all).
        fmin_hz: Lowest frequency of the peak search [Hz].
        fmax_hz: Highest frequency of the peak search [Hz].
        points: Frequencies of the peak search.
        chunk_size: Configurations per chunk (default :data:`DEFAULT_CHUNK`).
        force: Allow more than :data:`MAX_POINTS` configurations.

    Raises:
        ArgumentError: a bad argument (unknown joint, empty range, too many points, ...).
    """
    from platvib.analysis.frf import frequency_grid

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ArgumentError(f"needs an integer >= 0, got {seed!r}", field="--seed")
    if (grid is None) == (samples is None):
        raise ArgumentError("give either a grid or a number of samples", field="--grid/--samples")
    base = tuple(float(v) for v in spec.configuration(None, q))
    if grid is not None:
        if sobol:
            raise ArgumentError("--sobol samples; it does not apply to a grid", field="--sobol")
        axes = parse_grid(grid, spec) if isinstance(grid, str) else tuple(grid)
        for a in axes:
            _check_joint(spec, a.name, "--grid")
        kind = "grid"
        total = math.prod(a.count for a in axes)
        samples = 0
    else:
        if isinstance(samples, bool) or int(samples) != samples or samples < 1:
            raise ArgumentError(f"needs a positive integer, got {samples!r}", field="--samples")
        samples = int(samples)
        if joints is None:
            names = list(spec.joint_names)
        else:
            names = [j.strip() for j in joints.split(",")] if isinstance(joints, str) else joints
            names = [j for j in names if j]
            if not names:
                raise ArgumentError("no joint given", field="--joints")
        axes_list = []
        for name in names:
            _check_joint(spec, name, "--joints")
            if any(a.name == name for a in axes_list):
                raise ArgumentError(f"joint {name!r} is given twice", field="--joints")
            low, high = spec.joint_range(name)
            axes_list.append(Axis(name, float(low), float(high), 0))
        axes = tuple(axes_list)
        kind = "sobol" if sobol else "random"
        total = samples
    if total > MAX_POINTS and not force:
        raise ArgumentError(
            f"{total:.3g} configurations exceed {MAX_POINTS:.0e}: pass --force (force=True) "
            "if you mean it",
            field="--grid" if kind == "grid" else "--samples",
        )
    chunk = DEFAULT_CHUNK if chunk_size is None else int(chunk_size)
    if chunk < 1:
        raise ArgumentError(f"needs a positive integer, got {chunk_size!r}", field="--chunk")
    frequency_grid(fmin_hz, fmax_hz, points)  # validates the bounds
    return SweepPlan(
        spec=spec,
        model=str(model if model is not None else spec.name),
        kind=kind,
        axes=axes,
        base_q=base,
        samples=samples,
        seed=int(seed),
        fields=parse_fields(fields),
        fmin_hz=float(fmin_hz),
        fmax_hz=float(fmax_hz),
        points=int(points),
        chunk_size=chunk,
    )


# --------------------------------------------------------------------------- chunks

_ENGINES: dict = {}


def _engine(plan: SweepPlan):
    """The batch engine of a plan, built once per process."""
    from platvib.analysis.batch import BatchEngine

    key = (plan.spec, plan.fmin_hz, plan.fmax_hz, plan.points)
    engine = _ENGINES.get(key)
    if engine is None:
        _ENGINES.clear()
        engine = _ENGINES[key] = BatchEngine(plan.spec, plan.frequency_hz())
    return engine


def compute_chunk(plan: SweepPlan, index: int):
    """The table of one chunk as a ``pyarrow.Table`` (columns of :meth:`SweepPlan.columns`)."""
    import pyarrow as pa

    points, q = plan.configurations(index)
    cols = _engine(plan).evaluate(q, plan.fields)
    data = {"point": points}
    data.update(cols)
    return pa.table(data)


def part_name(index: int) -> str:
    """File name of a chunk's part."""
    return f"part-{index:06d}.parquet"


def run_chunk(plan: SweepPlan, out: str, index: int) -> tuple[int, int]:
    """Compute one chunk and write its part file atomically (temporary name, then rename).

    Runs in a local worker process or on a Dask worker as well as in-process.

    Returns:
        ``(index, rows)``.
    """
    import pyarrow.parquet as pq

    table = compute_chunk(plan, index)
    final = Path(out) / part_name(index)
    tmp = Path(out) / f".{part_name(index)}.{os.getpid()}.{time.monotonic_ns()}.tmp"
    with open(tmp, "wb") as fh:  # on disk before the rename: no truncated part after a crash
        pq.write_table(table, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, final)
    _fsync_dir(Path(out))
    return index, table.num_rows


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


def _set_single_thread() -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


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


# --------------------------------------------------------------------------- progress


class Progress:
    """A one-line progress bar with rate and ETA on stderr (only when enabled).

    Args:
        total: Configurations to do in this run.
        enabled: Draw it (the caller decides: a terminal and not ``--quiet``).
    """

    def __init__(self, total: int, enabled: bool, stream=None):
        self.total = max(int(total), 1)
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self.start = time.perf_counter()
        self._last = 0.0

    def update(self, rows: int) -> None:
        """Count rows done and redraw (at most 10 times a second)."""
        self.done += rows
        now = time.perf_counter()
        if self.enabled and (now - self._last > 0.1 or self.done >= self.total):
            self._last = now
            self.stream.write("\r" + self.line(now))
            self.stream.flush()

    def line(self, now: float | None = None) -> str:
        """The bar as text: ``[#####-----]  50.0% 500/1000 cfg  2.1e+04 cfg/s  ETA 0:00:02``."""
        now = time.perf_counter() if now is None else now
        elapsed = max(now - self.start, 1e-9)
        frac = min(self.done / self.total, 1.0)
        rate = self.done / elapsed
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        eta_text = time.strftime("%H:%M:%S", time.gmtime(eta)) if math.isfinite(eta) else "--:--:--"
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        count = f"{self.done}/{self.total} cfg"
        return f"[{bar}] {100 * frac:5.1f}% {count}  {rate:.3g} cfg/s  ETA {eta_text}"

    def close(self) -> None:
        """End the line."""
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


# --------------------------------------------------------------------------- running


@dataclass(frozen=True)
class SweepResult:
    """What a run did.

    Attributes:
        out: The output directory.
        points: Configurations of the whole sweep.
        chunks: Chunks of the whole sweep.
        skipped: Chunks already done before this run (resume).
        written: Chunks written by this run.
        rows: Configurations computed by this run.
        seconds: Wall time of this run [s].
    """

    out: str
    points: int
    chunks: int
    skipped: int
    written: int
    rows: int
    seconds: float

    @property
    def rate(self) -> float:
        """Configurations per second of this run."""
        return self.rows / self.seconds if self.seconds > 0 else float("nan")

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        doc = dataclasses.asdict(self)
        doc["rate_per_s"] = self.rate
        return doc


def run_sweep(
    plan: SweepPlan,
    out: str | os.PathLike,
    *,
    resume: bool = False,
    workers: int = 1,
    scheduler: str | Any | None = None,
    progress: bool | None = None,
    max_chunks: int | None = None,
    quiet: bool = False,
) -> SweepResult:
    """Run a sweep into a directory of Parquet parts (see the module docstring).

    Args:
        plan: The sweep.
        out: Output directory (created; must be new, empty, or hold this same sweep).
        resume: Continue the sweep in ``out`` (required when ``out`` already holds it).
        workers: Local worker processes (1: in this process).
        scheduler: Address of a Dask distributed scheduler (or a ``distributed.Client``):
            the chunks run on that cluster, which must see ``out``.
        progress: Draw a progress bar on stderr (default: when stderr is a terminal).
        max_chunks: Stop after this many chunks (for tests and benchmarks).
        quiet: Do not report damaged parts (deleted and computed again) on stderr.

    Returns:
        What was done.

    Raises:
        ArgumentError: bad ``out`` (another model or arguments, not a sweep, another sweep
            running there), bad workers, a scheduler that does not answer.
        DataError: the Dask workers wrote their parts elsewhere (no shared file system).
    """
    t0 = time.perf_counter()
    # absolute: local and Dask workers do not share this process's working directory
    out_path = Path(out).expanduser().absolute()
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ArgumentError(f"needs a positive integer, got {workers!r}", field="--workers")
    if scheduler is not None and workers != 1:
        raise ArgumentError("give --workers or --scheduler, not both", field="--workers")
    if out_path.exists() and not out_path.is_dir():
        raise ArgumentError("exists and is not a directory", file=str(out_path), field="--out")
    client, own = (None, False) if scheduler is None else _connect(scheduler)
    try:
        with _lock_dir(out_path) as lock:
            return _run_locked(
                plan, out_path, t0, resume, workers, client, progress, max_chunks, quiet, lock.fd
            )
    finally:
        if own:
            client.close()


def _connect(scheduler) -> tuple[Any, bool]:
    """A Dask client for ``scheduler`` (an address or a client) and whether we made it."""
    if hasattr(scheduler, "submit"):
        return scheduler, False
    from distributed import Client

    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT_S), True
    except (ValueError, OSError, TimeoutError) as exc:
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ArgumentError(
            f"cannot connect to the Dask scheduler {scheduler!r}: {text}", field="--scheduler"
        ) from None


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


def _run_locked(plan, out_path, t0, resume, workers, client, progress, max_chunks, quiet, lock_fd):
    done = _prepare_dir(plan, out_path, resume, quiet)
    todo = [i for i in range(plan.n_chunks) if i not in done]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    rows_todo = sum(plan.chunk_bounds(i)[1] - plan.chunk_bounds(i)[0] for i in todo)
    bar = Progress(rows_todo, sys.stderr.isatty() if progress is None else bool(progress))
    finished = set(done)
    last_write = [time.perf_counter()]

    def record(index: int, rows: int) -> None:
        finished.add(index)
        bar.update(rows)
        now = time.perf_counter()
        if now - last_write[0] > 1.0:
            _write_manifest(out_path, _manifest(plan, finished, False))
            last_write[0] = now

    try:
        if client is not None:
            try:
                _run_dask(plan, str(out_path), todo, client, record)
            except FileNotFoundError:
                finished.difference_update(todo)
                raise _not_shared(out_path) from None
            missing = [i for i in todo if not (out_path / part_name(i)).is_file()]
            if missing:
                finished.difference_update(missing)
                raise _not_shared(out_path)
        elif workers > 1:
            _run_local(plan, str(out_path), todo, int(workers), record, lock_fd)
        else:
            for i in todo:
                record(*run_chunk(plan, str(out_path), i))
    finally:
        bar.close()
        complete = len(finished) == plan.n_chunks
        _write_manifest(out_path, _manifest(plan, finished, complete))
    written = len(finished) - len(done)
    return SweepResult(
        out=str(out_path),
        points=plan.total,
        chunks=plan.n_chunks,
        skipped=len(done),
        written=written,
        rows=bar.done,
        seconds=time.perf_counter() - t0,
    )


def _close_inherited(fd: int | None) -> None:
    """In a forked worker: drop the copy of the lock's descriptor (the parent holds the lock)."""
    if fd is not None:
        try:
            os.close(fd)
        except OSError:
            pass


def _run_local(plan, out, todo, workers, record, lock_fd=None) -> None:
    import multiprocessing
    import threading
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    _set_single_thread()
    # fork (fast start, works from any script) when this process has no other thread, which
    # makes it safe; else spawn (e.g. in a Jupyter kernel, which runs threads)
    methods = multiprocessing.get_all_start_methods()
    single = threading.active_count() == 1
    ctx = multiprocessing.get_context("fork" if single and "fork" in methods else "spawn")
    pending = iter(todo)
    forked = ctx.get_start_method() == "fork"
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=ctx,
        initializer=_close_inherited,
        initargs=(lock_fd if forked else None,),
    ) as pool:
        running = set()
        for i in pending:
            running.add(pool.submit(run_chunk, plan, out, i))
            if len(running) >= 2 * workers:
                break
        while running:
            finished, running = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                record(*fut.result())
                nxt = next(pending, None)
                if nxt is not None:
                    running.add(pool.submit(run_chunk, plan, out, nxt))


def _not_shared(out: Path) -> DataError:
    return DataError(
        "the Dask workers do not see this directory: give a path on a shared file system",
        file=str(out),
    )


def _run_dask(plan, out, todo, client, record) -> None:
    from distributed import as_completed

    n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
    window = 4 * n_workers
    pending = iter(todo)
    # hash=False: a fresh key per run; with content hashing a rerun of the same plan could
    # reuse the key of a future still being released ("lost dependencies")
    plan_f = client.scatter(plan, broadcast=True, hash=False)
    futures = [
        client.submit(run_chunk, plan_f, out, i, pure=False)
        for i in (next(pending, None) for _ in range(window))
        if i is not None
    ]
    queue = as_completed(futures)
    for fut in queue:
        record(*fut.result())
        nxt = next(pending, None)
        if nxt is not None:
            queue.add(client.submit(run_chunk, plan_f, out, nxt, pure=False))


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


def sweep(
    model: str | ModelSpec = "paper",
    *,
    out: str | os.PathLike | None = None,
    grid: str | Sequence[Axis] | None = None,
    samples: int | None = None,
    sobol: bool = False,
    seed: int = 0,
    joints: str | Sequence[str] | None = None,
    config: str | None = None,
    q: Sequence[float] | None = None,
    rigid: bool = False,
    gravity: bool = True,
    fields: str | Sequence[str] | None = None,
    fmin_hz: float = 1.0,
    fmax_hz: float = 100.0,
    points: int = 100,
    chunk_size: int | None = None,
    resume: bool = False,
    workers: int = 1,
    scheduler: str | Any | None = None,
    force: bool = False,
    progress: bool = False,
    load: bool = True,
):
    """Sweep a model over configurations; the Python face of ``platvib sweep``.

    Args:
        model: A built-in name, a model file, or a :class:`ModelSpec`.
        out: Output directory of Parquet parts; None computes in memory.
        grid: Grid axes, e.g. ``"theta2=-3.14:3.14:64,theta3=-2:2:64"``.
        samples: Number of sampled configurations (instead of ``grid``).
        sobol: Scrambled Sobol sampling instead of uniform random.
        seed: Seed of the sampling.
        joints: Joints to sample (default all).
        config: Named configuration holding the unswept joints (default ``default``).
        q: Explicit values of every joint (instead of ``config``).
        rigid: Drop the isolator.
        gravity: Include the gravity stiffness.
        fields: Field groups (default all: ``f,zeta,mass,peak,sag``).
        fmin_hz: Lowest frequency of the peak search [Hz].
        fmax_hz: Highest frequency of the peak search [Hz].
        points: Frequencies of the peak search.
        chunk_size: Configurations per chunk.
        resume: Continue the sweep in ``out``.
        workers: Local worker processes.
        scheduler: Dask scheduler address (or client).
        force: Allow more than :data:`MAX_POINTS` configurations.
        progress: Draw a progress bar on stderr.
        load: Return the table (False: return the :class:`SweepResult`, for huge sweeps).

    Returns:
        The table as a pandas DataFrame (one row per configuration, ordered by ``point``).
    """
    from platvib.model.spec import load_model

    spec = load_model(model) if not isinstance(model, ModelSpec) else model
    name = str(model) if not isinstance(model, ModelSpec) else spec.name
    if q is not None and config is not None:
        raise ArgumentError("give config or q, not both", field="q")
    base = spec.configuration(config, q)
    if rigid:
        spec = spec.rigid()
    if not gravity:
        spec = spec.without_gravity()
    plan = make_plan(
        spec,
        model=name,
        grid=grid,
        samples=samples,
        sobol=sobol,
        seed=seed,
        joints=joints,
        q=base,
        fields=fields,
        fmin_hz=fmin_hz,
        fmax_hz=fmax_hz,
        points=points,
        chunk_size=chunk_size,
        force=force,
    )
    if out is None:
        import pandas as pd

        parts = [compute_chunk(plan, i).to_pandas() for i in range(plan.n_chunks)]
        return pd.concat(parts, ignore_index=True)
    result = run_sweep(
        plan, out, resume=resume, workers=workers, scheduler=scheduler, progress=progress
    )
    return read_sweep(out) if load else result
