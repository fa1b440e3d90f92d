#!/usr/bin/env python
"""Whole-process times of the commands a user waits for, against their targets.

Each job is started as a fresh process (the way a user starts it: imports, model building,
figures, files), several times; the figures are that process's wall time and its CPU time
(user + system, of it and of the processes it waited for: a notebook's kernel included),
as min / median / max over the runs. Quote the median.

Jobs and targets (issue 16, item 6):

- ``analyze``: ``platvib analyze`` (the README's example: default model, writes
  ``platvib-out/`` in a scratch directory), under 2.5 s;
- ``gif``: ``platvib modes --gif mode1.gif``, under 5 s;
- ``nb:<name>``: each notebook in ``notebooks/``, executed as ``tests/test_notebooks.py``
  does (nbclient, kernel python3, in a scratch directory), under 20 s.

Each job is run beside an alternative in the same rounds (A B A B ...: a drift of the
machine's speed moves both), and the ratio job/alternative is printed:

- by default the floor of the job: the imports alone for the commands (``python -c "import
  platvib.cli.main, pinocchio, scipy.linalg, matplotlib.figure, ..."``: what they cannot do
  without), and an empty notebook through the same nbclient for the notebooks (the kernel's
  start);
- with ``--baseline REV``: the same job run from the source of the git revision REV (its
  ``platvib/`` and ``notebooks/``, taken with ``git archive`` and put first on
  ``PYTHONPATH``), i.e. the old code path.

The load average is printed before and after: on a shared machine, read the figures with it
(with more runnable processes than processors, wall time grows beyond CPU time: the CPU
time is then the better measure of the job itself).

Usage::

    python scripts/bench_commands.py [--runs N] [--only analyze,gif,nb:01...] [--baseline REV]
"""

from __future__ import annotations

import argparse
import io
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGETS_S = {"analyze": 2.5, "gif": 5.0, "nb": 20.0}

#: What a command cannot do without: the libraries ``analyze`` and ``modes --gif`` import.
_IMPORTS = (
    "import platvib.cli.main, pinocchio, scipy.linalg, matplotlib.figure,"
    " matplotlib.backends.backend_agg"
)

#: Executes one notebook the way tests/test_notebooks.py does (argv: notebook, scratch dir).
_RUN_NOTEBOOK = """
import sys
import nbformat
from nbclient import NotebookClient
nb = nbformat.read(sys.argv[1], as_version=4)
client = NotebookClient(nb, kernel_name="python3", timeout=600,
                        resources={"metadata": {"path": sys.argv[2]}})
client.execute()
errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
          if o.output_type == "error"]
sys.exit(1 if errors else 0)
"""


@dataclass
class Samples:
    """Wall and CPU seconds of the runs of one command."""

    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    failed: int = 0


def run_once(argv: list[str], cwd: Path, env: dict) -> tuple[float, float, int]:
    """(wall, cpu, exit status) of one whole process; cpu counts what it waited for."""
    start = time.perf_counter()
    proc = subprocess.Popen(
        argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    return wall, usage.ru_utime + usage.ru_stime, proc.returncode


def jobs(source: Path, only: list[str] | None) -> dict[str, list[str]]:
    """The jobs' command lines, the notebooks from ``source`` (a checkout of platvib)."""
    py = sys.executable
    cli = [py, "-c", "import sys; from platvib.cli import main; sys.exit(main())"]
    out = {"analyze": [*cli, "analyze"], "gif": [*cli, "modes", "--gif", "mode1.gif"]}
    for nb in sorted((source / "notebooks").glob("*.ipynb")):
        out[f"nb:{nb.stem}"] = [py, "-c", _RUN_NOTEBOOK, str(nb), "."]
    if only:
        out = {k: v for k, v in out.items() if any(k.startswith(o) for o in only)}
    return out


def floors(names: list[str], scratch: Path) -> dict[str, list[str]]:
    """The default alternative of each job: what it costs to start at all."""
    import nbformat

    empty = scratch / "empty.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")]), empty)
    py = sys.executable
    return {
        n: (
            [py, "-c", _RUN_NOTEBOOK, str(empty), "."]
            if n.startswith("nb:")
            else [py, "-c", _IMPORTS]
        )
        for n in names
    }


def checkout(rev: str, into: Path) -> Path:
    """``platvib/`` and ``notebooks/`` of git revision ``rev``, unpacked under ``into``."""
    data = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "platvib", "notebooks"],
        check=True,
        capture_output=True,
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into


def _row(label: str, values: list[float]) -> str:
    if not values:
        return f"  {label:<6} (no successful run)"
    lo, med, hi = min(values), statistics.median(values), max(values)
    return f"  {label:<6} min {lo:7.2f}  median {med:7.2f}  max {hi:7.2f} s"


def _load() -> str:
    try:
        return "load average " + " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover - not every system has it
        return "load average unknown"


def measure(name, argv, alt_argv, runs, env, alt_env, scratch) -> tuple[Samples, Samples]:
    """``runs`` rounds of the job and its alternative, interleaved, each in a fresh dir."""
    ours, theirs = Samples(), Samples()
    for k in range(runs):
        for samples, cmd, e in ((ours, argv, env), (theirs, alt_argv, alt_env)):
            cwd = scratch / f"{name.replace(':', '_')}-{k}-{id(samples)}"
            cwd.mkdir()
            wall, cpu, status = run_once(cmd, cwd, e)
            shutil.rmtree(cwd, ignore_errors=True)
            if status:
                samples.failed += 1
                continue
            samples.wall.append(wall)
            samples.cpu.append(cpu)
    return ours, theirs


def report(name: str, ours: Samples, theirs: Samples, alt_label: str) -> None:
    target = TARGETS_S["nb" if name.startswith("nb:") else name]
    print(f"{name}  (target {target:g} s)")
    print(_row("wall", ours.wall))
    print(_row("cpu", ours.cpu))
    if ours.failed:
        print(f"  FAILED in {ours.failed} run(s)")
    for label, values in (("wall", ours.wall), ("cpu", ours.cpu)):
        if values:
            med = statistics.median(values)
            verdict = "met" if med < target else "NOT met"
            print(f"  median {label} / target: {med / target:.2f} ({verdict})")
    if ours.wall and theirs.wall:
        for label, a, b in (("wall", ours.wall, theirs.wall), ("cpu", ours.cpu, theirs.cpu)):
            ratio = statistics.median(a) / statistics.median(b)
            its = statistics.median(b)
            print(f"  {label} ratio vs {alt_label}: {ratio:.2f} (its median {its:.2f} s)")
    elif theirs.failed:
        print(f"  {alt_label}: failed in {theirs.failed} run(s)")
    print(flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="runs of each job (default 5)")
    parser.add_argument("--only", help="comma-separated job-name prefixes (analyze, gif, nb:03)")
    parser.add_argument("--baseline", metavar="REV", help="compare with git revision REV")
    args = parser.parse_args()
    only = [o.strip() for o in args.only.split(",")] if args.only else None
    env = dict(os.environ, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    with tempfile.TemporaryDirectory(prefix="bench-commands-") as tmp:
        scratch = Path(tmp)
        todo = jobs(ROOT, only)
        if args.baseline:
            old = checkout(args.baseline, scratch / "baseline")
            old_jobs = jobs(old, only)
            alt = {n: old_jobs.get(n, ["false"]) for n in todo}
            alt_env = dict(env, PYTHONPATH=os.pathsep.join([str(old), env["PYTHONPATH"]]))
            alt_label = f"{args.baseline}"
        else:
            alt, alt_env, alt_label = (
                floors(list(todo), scratch),
                env,
                "the start alone (imports/kernel)",
            )
        print(f"{len(todo)} jobs x {args.runs} runs, {os.cpu_count()} cpus, {_load()}\n")
        for name, argv in todo.items():
            ours, theirs = measure(name, argv, alt[name], args.runs, env, alt_env, scratch)
            report(name, ours, theirs, alt_label)
    print(_load())
    return 0


if __name__ == "__main__":
    sys.exit(main())
