"""Configuration sweeps at scale: grids and samples, chunked Parquet output, resume, workers, Dask.

A sweep is a :class:`SweepPlan` (model variant, configurations, fields, chunking) run chunk by
chunk through :class:`platvib.analysis.batch.BatchEngine` (one stacked modal pipeline per
block of rows, the matrices from the D-H kinematics or, for a URDF arm, from Pinocchio pose
by pose; a rocking platform row by row). Each chunk becomes one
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
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from platvib.apps.sweep_move import parse_move
from platvib.apps.sweep_plan import (
    Axis,
    SweepPlan,
    make_plan,
    parse_grid,
)
from platvib.apps.sweep_store import (
    LOCK,
    MANIFEST,
    _lock_dir,
    _manifest,
    _prepare_dir,
    _write_manifest,
    done_chunks,
    part_name,
    plan_identity,
    read_manifest,
    read_sweep,
    write_part,
)
from platvib.errors import ArgumentError, DataError, import_extra
from platvib.model.spec import ModelSpec

__all__ = [
    "CONNECT_TIMEOUT_S",
    "LOCK",
    "MANIFEST",
    "Axis",
    "Progress",
    "SweepResult",
    "compute_chunk",
    "done_chunks",
    "make_plan",
    "parse_grid",
    "read_manifest",
    "read_sweep",
    "run_chunk",
    "run_sweep",
    "sweep",
]

#: Time to wait for a Dask scheduler to answer [s].
CONNECT_TIMEOUT_S = 5


# --------------------------------------------------------------------------- chunks

_ENGINES: dict = {}
#: Engines kept per process (one per payload mass of a payload axis).
_ENGINE_CACHE = 64


def _engine(plan: SweepPlan, spec: ModelSpec | None = None):
    """The batch engine of a plan (or of ``spec``, the plan's model with a payload), built
    once per process."""
    from platvib.analysis.batch import BatchEngine

    spec = plan.spec if spec is None else spec
    key = (spec, plan.fmin_hz, plan.fmax_hz, plan.points)
    engine = _ENGINES.get(key)
    if engine is None:
        if len(_ENGINES) >= _ENGINE_CACHE:
            _ENGINES.clear()
        engine = _ENGINES[key] = BatchEngine(spec, plan.frequency_hz())
    return engine


def _chunk_columns(plan: SweepPlan, q, loads) -> dict:
    """The computed columns of a chunk's rows: one engine per payload mass (the rows of a
    payload axis share a few masses), the registered columns
    (:mod:`platvib.apps.sweep_columns`), the move's columns row by row."""
    import numpy as np

    from platvib.apps.sweep_columns import compute_columns, engine_fields
    from platvib.apps.sweep_move import move_values, payload_spec

    if loads is None:
        groups = [(plan.spec, np.arange(len(q)))]
    else:
        groups = [
            (payload_spec(plan.spec, m), np.flatnonzero(loads == m)) for m in np.unique(loads)
        ]
    cols: dict = {}
    fields = engine_fields(plan.fields)
    for spec, rows in groups:
        engine = _engine(plan, spec)
        if fields:
            part = engine.evaluate(q[rows], fields)
        else:  # registered columns only
            part = {name: q[rows, i] for i, name in enumerate(spec.joint_names)}
        part.update(compute_columns(engine, q[rows], plan.fields))
        if plan.move is not None:
            part.update(move_values(spec, q[rows], plan.move))
        for name, values in part.items():
            if name not in cols:
                cols[name] = np.empty(len(q), dtype=np.asarray(values).dtype)
            cols[name][rows] = values
    return cols


def compute_chunk(plan: SweepPlan, index: int):
    """The table of one chunk as a ``pyarrow.Table`` (columns of :meth:`SweepPlan.columns`).

    Args:
        plan: The sweep plan.
        index: The chunk's index (0-based).
    """
    import pyarrow as pa

    points, q = plan.configurations(index)
    loads = plan.payloads(index)
    cols = _chunk_columns(plan, q, loads)
    data = {"point": points}
    data.update({n: cols.pop(n) for n in plan.spec.joint_names})
    if loads is not None:
        data["payload"] = loads
    data.update(cols)
    return pa.table(data)


def run_chunk(plan: SweepPlan, out: str, index: int) -> tuple[int, int]:
    """Compute one chunk and write its part file atomically (temporary name, then rename).

    Runs in a local worker process or on a Dask worker as well as in-process.

    Args:
        plan: The sweep plan.
        out: The sweep directory.
        index: The chunk's index (0-based).

    Returns:
        ``(index, rows)``.
    """
    return index, write_part(compute_chunk(plan, index), out, index, plan_identity(plan))


def _set_single_thread() -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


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
        """Count rows done and redraw (at most 10 times a second).

        Args:
            rows: Configurations just finished.
        """
        self.done += rows
        now = time.perf_counter()
        if self.enabled and (now - self._last > 0.1 or self.done >= self.total):
            self._last = now
            self.stream.write("\r" + self.line(now))
            self.stream.flush()

    def line(self, now: float | None = None) -> str:
        """The bar as text: ``[#####-----]  50.0% 500/1000 cfg  2.1e+04 cfg/s  ETA 0:00:02``.

        Args:
            now: Current ``time.perf_counter()`` [s] (default: now).
        """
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
        raise ArgumentError(f"needs a positive integer, got {workers!r}", field="workers")
    if scheduler is not None and workers != 1:
        raise ArgumentError("give workers or scheduler, not both", field="workers/scheduler")
    if out_path.exists() and not out_path.is_dir():
        raise ArgumentError("exists and is not a directory", file=str(out_path), field="out")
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
    Client = import_extra("distributed", "dask", "a sweep on a Dask scheduler").Client

    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT_S), True
    except (ValueError, OSError, TimeoutError) as exc:
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ArgumentError(
            f"cannot connect to the Dask scheduler {scheduler!r}: {text}", field="scheduler"
        ) from None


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
    """In a worker: Ctrl-C is the parent's to handle (the terminal sends it to every process
    of the group: each worker printed its own traceback above the one-line message); in a
    forked worker, drop the copy of the lock's descriptor (the parent holds the lock)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):  # blocked by the parent while it started us
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if fd is not None:
        try:
            os.close(fd)
        except OSError:
            pass


def _run_local(plan, out, todo, workers, record, lock_fd=None) -> None:
    import multiprocessing
    import signal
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
        # the first submissions start the workers: SIGINT blocked meanwhile, so that a
        # worker is born deaf to Ctrl-C (a signal in its bootstrap printed a traceback);
        # one that came meanwhile is delivered to this process once unblocked
        mask = hasattr(signal, "pthread_sigmask")
        try:
            old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if mask else None
            try:
                for i in pending:
                    running.add(pool.submit(run_chunk, plan, out, i))
                    if len(running) >= 2 * workers:
                        break
            finally:
                if mask:
                    signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
            while running:
                finished, running = wait(running, return_when=FIRST_COMPLETED)
                for fut in finished:
                    record(*fut.result())
                    nxt = next(pending, None)
                    if nxt is not None:
                        running.add(pool.submit(run_chunk, plan, out, nxt))
        except KeyboardInterrupt:  # stop now: a worker's half-written temporary is removed
            _stop_workers(pool)  # by the next run (--resume); finished parts are kept
            raise


def _stop_workers(pool) -> None:
    """End a process pool's workers at once (they ignore SIGINT) and drop queued chunks."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5)


def _not_shared(out: Path) -> DataError:
    return DataError(
        "the Dask workers do not see this directory: give a path on a shared file system",
        file=str(out),
    )


def _run_dask(plan, out, todo, client, record) -> None:
    as_completed = import_extra("distributed", "dask", "a sweep on a Dask scheduler").as_completed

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
    move: str | None = None,
    move_shaper: str = "zvd",
):
    """Sweep a model over configurations; the Python face of ``platvib sweep``.

    Long because of its argument list and their documentation: the body is short.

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
        move: Standard move ``AXIS:DISTANCE:VMAX:AMAX`` whose residual columns to add
            (:mod:`platvib.apps.sweep_move`).
        move_shaper: Shaper of ``move_residual_shaped_m``.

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
        move=None if move is None else parse_move(move, move_shaper),
    )
    if out is None:
        import pandas as pd

        parts = [compute_chunk(plan, i).to_pandas() for i in range(plan.n_chunks)]
        return pd.concat(parts, ignore_index=True)
    result = run_sweep(
        plan, out, resume=resume, workers=workers, scheduler=scheduler, progress=progress
    )
    return read_sweep(out) if load else result
