"""Sweeps: plans, Parquet parts and manifest, resume after SIGKILL, workers, Dask, CLI, maps."""

from __future__ import annotations

import io
import json
import math
import multiprocessing
import os
import random
import signal
import sys
import time

import numpy as np
import pandas as pd
import pytest

from platvib.analysis.batch import BatchEngine
from platvib.apps.sweep import (
    LOCK,
    MANIFEST,
    Axis,
    Progress,
    compute_chunk,
    done_chunks,
    make_plan,
    parse_grid,
    read_manifest,
    read_sweep,
    run_sweep,
    sweep,
)
from platvib.cli import main
from platvib.errors import ArgumentError, DataError
from platvib.model.spec import load_model

GRID = "theta2=-3:3:7,theta3=-2:2:5"


@pytest.fixture(scope="module")
def paper():
    return load_model("paper")


def in_memory(plan) -> pd.DataFrame:
    return pd.concat(
        [compute_chunk(plan, i).to_pandas() for i in range(plan.n_chunks)], ignore_index=True
    )


# --------------------------------------------------------------------------- plans


def test_grid_plan_configurations(paper):
    plan = make_plan(paper, grid=GRID, chunk_size=4)
    assert plan.total == 35 and plan.n_chunks == 9
    table = in_memory(plan)
    assert table["point"].tolist() == list(range(35))
    # first axis slowest, both ends included; unswept joints at the default configuration
    np.testing.assert_allclose(table["theta2"].to_numpy()[::5], np.linspace(-3, 3, 7))
    np.testing.assert_allclose(table["theta3"].to_numpy()[:5], np.linspace(-2, 2, 5))
    base = paper.configuration()
    for name in ("theta1", "theta4", "theta5", "theta6"):
        assert (table[name] == base[paper.joint_names.index(name)]).all()
    # a row is what the engine gives for that configuration
    q = table[list(paper.joint_names)].to_numpy()
    direct = BatchEngine(paper).evaluate(q)
    for name, values in direct.items():
        np.testing.assert_array_equal(table[name].to_numpy(), values)


def test_grid_of_whole_joint_range(paper):
    (axis,) = parse_grid("theta2=9", paper)
    assert (axis.low, axis.high, axis.count) == (-math.pi, math.pi, 9)


@pytest.mark.parametrize("sobol", [False, True])
def test_samples_within_ranges_and_reproducible(paper, sobol):
    plan = make_plan(paper, samples=300, sobol=sobol, seed=4, joints="theta2,theta5", chunk_size=64)
    a, b = in_memory(plan), in_memory(plan)
    pd.testing.assert_frame_equal(a, b)
    assert a["theta2"].between(-math.pi, math.pi).all() and a["theta2"].nunique() == 300
    assert (a["theta1"] == paper.configuration()[0]).all()
    other = in_memory(make_plan(paper, samples=300, sobol=sobol, seed=5, joints="theta2,theta5"))
    assert not np.allclose(a["theta2"], other["theta2"])


def test_sobol_chunks_continue_one_sequence(paper):
    from scipy.stats import qmc

    plan = make_plan(paper, samples=40, sobol=True, seed=1, joints="theta3", chunk_size=16)
    u = qmc.Sobol(d=1, scramble=True, seed=1).random(64)[:40, 0]
    np.testing.assert_allclose(in_memory(plan)["theta3"], -math.pi + 2 * math.pi * u, rtol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"grid": "theta9=0:1:3"}, "no joint 'theta9'"),
        ({"grid": "theta2=1:0:3"}, "empty range"),
        ({"grid": "theta2=0:1:0"}, "at least 1 point"),
        ({"grid": "theta2=0:1"}, "not JOINT=LOW:HIGH:COUNT"),
        ({"grid": "theta2=-1:1:1000000,theta3=-1:1:1000000"}, "force=True"),
        ({"samples": 0}, "positive integer"),
        ({"samples": 10, "joints": "theta1,nope"}, "no joint 'nope'"),
        ({"grid": GRID, "fields": "f,frequency"}, "unknown field"),
        ({"grid": GRID, "fmin_hz": 5.0, "fmax_hz": 2.0}, "fmin_hz < fmax_hz"),
        ({"samples": 10, "seed": -1}, "--seed|integer >= 0"),
        ({"samples": 10, "seed": 1.5}, "integer >= 0"),
    ],
)
def test_bad_arguments(paper, kwargs, match):
    with pytest.raises(ArgumentError, match=match):
        make_plan(paper, **kwargs)


def test_force_allows_huge_grid(paper):
    plan = make_plan(paper, grid="theta2=-1:1:1000000,theta3=-1:1:1000000", force=True)
    assert plan.total == 10**12
    points, q = plan.configurations(plan.n_chunks - 1)
    assert points[-1] == 10**12 - 1 and q[-1, 1] == 1.0 and q[-1, 2] == 1.0


@pytest.mark.parametrize("count", [2, 3, 7, 10, 49, 100, 1001, 12345, 99991])
def test_axis_values_bit_for_bit_linspace(count):
    rng = np.random.default_rng(count)
    for low, high in [(-3.0, 3.0), (-math.pi, math.pi), tuple(np.sort(rng.normal(size=2) * 5))]:
        axis = Axis("theta2", float(low), float(high), count)
        expected = np.linspace(low, high, count)
        assert np.array_equal(axis.values(), expected)
        assert axis.values()[-1] == high
        ix = rng.integers(0, count, 50)
        ix[0] = count - 1
        got = axis.values_at(ix)
        assert got.view(np.int64).tolist() == expected[ix].view(np.int64).tolist()


def test_long_axis_chunk_does_not_build_the_axis(paper):
    import tracemalloc

    plan = make_plan(paper, grid="theta2=-3:3:30000000", chunk_size=1000, fields="f")
    tracemalloc.start()
    try:
        points, q = plan.configurations(plan.n_chunks - 1)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2_000_000  # the whole axis would be 240 MB
    assert points[-1] == 30_000_000 - 1 and q[-1, 1] == 3.0
    step = 6.0 / (30_000_000 - 1)
    assert q[0, 1] == points[0] * step - 3.0


# --------------------------------------------------------------------------- storage


def test_directory_reads_as_one_table_with_manifest(paper, tmp_path):
    out = tmp_path / "s"
    plan = make_plan(paper.rigid(), model="paper", grid=GRID, chunk_size=8, fields="f,peak")
    result = run_sweep(plan, out)
    assert (result.written, result.skipped, result.rows) == (5, 0, 35)
    table = pd.read_parquet(out)
    pd.testing.assert_frame_equal(table, in_memory(plan))
    assert list(table.columns) == plan.columns()
    doc = read_manifest(out)
    assert doc["model"] == "paper" and doc["complete"] is True
    assert doc["arguments"]["variant"] == "rigid" and doc["arguments"]["fields"] == ["f", "peak"]
    assert [c["file"] for c in doc["chunks"]] == sorted(os.listdir(out))[1:]
    assert sum(c["rows"] for c in doc["chunks"]) == 35
    assert not [p for p in os.listdir(out) if p.startswith(".")]


def test_resume_continues_and_refuses_other_sweeps(paper, tmp_path):
    out = tmp_path / "s"
    plan = make_plan(paper, grid=GRID, chunk_size=6)
    first = run_sweep(plan, out, max_chunks=2)
    assert first.written == 2 and read_manifest(out)["complete"] is False
    with pytest.raises(ArgumentError, match="pass resume=True"):
        run_sweep(plan, out)
    rest = run_sweep(plan, out, resume=True)
    assert (rest.skipped, rest.written) == (2, 4)
    pd.testing.assert_frame_equal(read_sweep(out), in_memory(plan))
    again = run_sweep(plan, out, resume=True)
    assert again.written == 0 and again.rows == 0
    other_args = make_plan(paper, grid="theta2=-3:3:8", chunk_size=6)
    with pytest.raises(ArgumentError, match="different arguments"):
        run_sweep(other_args, out, resume=True)
    with pytest.raises(ArgumentError, match="different arguments.*variant"):
        run_sweep(make_plan(paper.rigid(), grid=GRID, chunk_size=6), out, resume=True)
    ur3 = load_model("ur3")
    with pytest.raises(ArgumentError, match="sweep of model 'paper', not of 'ur3'"):
        run_sweep(make_plan(ur3, grid="shoulder_lift_joint=-1:1:3"), out, resume=True)
    stiffer = type(paper)(**{**paper.__dict__, "gravity": 9.0})
    with pytest.raises(ArgumentError, match="different arguments.*gravity"):
        run_sweep(make_plan(stiffer, grid=GRID, chunk_size=6), out, resume=True)


def test_refuses_foreign_directory(paper, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ArgumentError, match="holds no sweep"):
        run_sweep(make_plan(paper, grid=GRID), tmp_path)
    with pytest.raises(DataError, match="not a sweep directory"):
        read_sweep(tmp_path)


def _killable_child(plan, out):  # runs in a forked process
    run_sweep(plan, out, resume=True, progress=False)


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume_equals_uninterrupted(paper, tmp_path):
    plan = make_plan(paper, grid="theta2=-3:3:40,theta3=-2:2:25", chunk_size=5)  # 200 parts
    reference = in_memory(plan)
    out = tmp_path / "killed"
    ctx = multiprocessing.get_context("fork")
    rng = random.Random(1)
    kills, progress = 0, []

    def parts() -> int:
        return len(done_chunks(out))

    while kills < 12:
        before = parts() if out.exists() else 0
        child = ctx.Process(target=_killable_child, args=(plan, str(out)))
        child.start()
        # kill at a random moment after the child has made some progress (whatever the speed
        # of the machine): once a new part is there, within the next few chunks
        deadline = time.monotonic() + 60
        while child.is_alive() and time.monotonic() < deadline:
            if out.exists() and parts() > before:
                break
            time.sleep(0.001)
        time.sleep(rng.uniform(0.0, 0.01))
        if child.is_alive():
            os.kill(child.pid, signal.SIGKILL)
            kills += 1
        child.join()
        progress.append(parts())
        assert child.exitcode in (-signal.SIGKILL, 0)
        if child.exitcode == 0:
            break
    assert kills >= 10
    assert 0 < progress[-1] < plan.n_chunks, progress  # killed mid-sweep, not finished
    assert len(set(progress)) > 3  # the kills fell at different moments
    final = run_sweep(plan, out, resume=True)
    assert final.skipped == progress[-1] and final.skipped + final.written == plan.n_chunks
    pd.testing.assert_frame_equal(read_sweep(out), reference)
    pd.testing.assert_frame_equal(pd.read_parquet(out), reference)  # no duplicates, in order
    assert read_manifest(out)["complete"] is True
    assert not list(out.glob(".*.tmp"))


def test_local_workers_write_the_same_table(paper, tmp_path):
    plan = make_plan(paper, samples=500, seed=3, chunk_size=50)
    run_sweep(plan, tmp_path / "w2", workers=2)
    pd.testing.assert_frame_equal(read_sweep(tmp_path / "w2"), in_memory(plan))


@pytest.mark.slow
def test_dask_local_cluster_writes_the_same_table(paper, tmp_path):
    from distributed import LocalCluster

    plan = make_plan(paper, samples=300, seed=8, chunk_size=40, fields="f,zeta,sag")
    with LocalCluster(
        n_workers=1,
        threads_per_worker=2,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        result = run_sweep(plan, tmp_path / "d", scheduler=cluster.scheduler_address)
    assert result.written == plan.n_chunks
    pd.testing.assert_frame_equal(read_sweep(tmp_path / "d"), in_memory(plan))


# --------------------------------------------------------------------------- progress


def test_progress_bar_only_on_a_terminal(paper, tmp_path, monkeypatch):
    plan = make_plan(paper, grid=GRID, chunk_size=10, fields="f")
    quiet = io.StringIO()
    monkeypatch.setattr(sys, "stderr", quiet)  # not a terminal
    run_sweep(plan, tmp_path / "a")
    assert quiet.getvalue() == ""

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    run_sweep(plan, tmp_path / "b")
    text = tty.getvalue()
    assert "\r[" in text and "cfg/s" in text and "ETA" in text and "35/35" in text
    tty2 = Tty()
    monkeypatch.setattr(sys, "stderr", tty2)
    run_sweep(plan, tmp_path / "c", progress=False)  # --quiet
    assert tty2.getvalue() == ""


def test_progress_line():
    bar = Progress(1000, enabled=False)
    bar.update(250)
    line = bar.line(bar.start + 1.0)
    assert "25.0%" in line and "250/1000" in line and "250 cfg/s" in line
    assert "ETA 00:00:03" in line


# --------------------------------------------------------------------------- CLI and API


def test_cli_sweep_and_map(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["sweep", "paper", "--rigid", "--grid", "theta2=-3:3:6,theta3=-2:2:4", "--out", str(out)]
    assert main(argv + ["--json", "--chunk", "10"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["points"] == 24 and doc["chunks"] == 3 and "f1_hz" in doc["columns"]
    assert main(argv + ["--chunk", "10", "--resume", "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    png = tmp_path / "map.png"
    assert (
        main(
            ["map", str(out), "--x", "theta2", "--y", "theta3", "--value", "f1_hz", "-o", str(png)]
        )
        == 0
    )
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--grid", "theta7=0:1:3"], "no joint 'theta7'"),
        (["--grid", "theta2=2:2:4"], "empty range"),
        (["--grid", "theta2=-1:1:1000000,theta3=-1:1:1000000"], "--allow-large"),
        (["--samples", "10", "--fields", "f,bogus"], "unknown field"),
        (["--samples", "10", "--workers", "0"], "--workers"),
    ],
)
def test_cli_bad_arguments_exit_2_with_one_line(tmp_path, capsys, extra, match):
    assert main(["sweep", "paper", "--out", str(tmp_path / "x"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err and "Traceback" not in err


def test_cli_refuses_directory_of_another_model(tmp_path, capsys):
    out = tmp_path / "ur3"
    assert main(["sweep", "ur3", "--grid", "elbow_joint=-1:1:3", "--out", str(out), "--quiet"]) == 0
    assert main(["sweep", "paper", "--grid", "theta3=-1:1:3", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds a sweep of model 'ur3'" in err


def test_cli_map_errors(tmp_path, capsys):
    out = tmp_path / "r"
    assert (
        main(["sweep", "paper", "--samples", "30", "--fields", "f", "--out", str(out), "--quiet"])
        == 0
    )
    png = str(tmp_path / "m.png")
    assert main(["map", str(out), "--x", "theta2", "--y", "nope", "-o", png]) == 2
    assert "no column 'nope'" in capsys.readouterr().err
    assert main(["map", str(out), "--x", "theta2", "--y", "theta3", "-o", png]) == 2
    assert "not a grid" in capsys.readouterr().err
    assert main(["map", str(tmp_path / "none"), "--x", "theta2", "--y", "theta3", "-o", png]) == 2
    assert MANIFEST in capsys.readouterr().err


def test_python_api_returns_dataframe(tmp_path):
    table = sweep("paper", grid="theta2=-1:1:3,theta3=-1:1:4", rigid=True, fields="f,sag")
    assert isinstance(table, pd.DataFrame) and table.shape == (12, 1 + 6 + 6 + 1)
    on_disk = sweep(
        "paper",
        grid="theta2=-1:1:3,theta3=-1:1:4",
        rigid=True,
        fields="f,sag",
        out=tmp_path / "api",
        chunk_size=5,
    )
    pd.testing.assert_frame_equal(on_disk, table)


def test_heatmap_grid(paper):
    from platvib.plot.maps import grid_table, heatmap

    table = sweep(paper, grid="theta2=-1:1:3,theta3=-1:1:4,theta4=0:1:2", fields="f")
    with pytest.raises(ArgumentError, match="--agg"):
        grid_table(table, "theta2", "theta3", "f1_hz")
    grid = grid_table(table, "theta2", "theta3", "f1_hz", agg="min")
    assert grid.shape == (4, 3)
    expected = table.groupby(["theta3", "theta2"])["f1_hz"].min().unstack()
    np.testing.assert_allclose(grid.to_numpy(), expected.to_numpy())
    fig = heatmap(grid, "theta2", "theta3", "f1_hz")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "theta2 [rad]" and ax.get_title()
    assert fig.axes[1].get_ylabel() == "f1_hz [Hz]"


def test_random_rows_of_a_sweep_equal_platvib_modes(paper, tmp_path):
    from platvib.analysis.frf import frf
    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes, static_sag

    table = sweep(paper, samples=400, seed=12, out=tmp_path / "s", chunk_size=128)
    rng = np.random.default_rng(0)
    for row in rng.choice(len(table), 6, replace=False):
        got = table.iloc[row]
        lin = linearize(paper, got[list(paper.joint_names)].to_numpy())
        res = modes(lin)
        n = res.omega.size
        np.testing.assert_allclose(
            got[[f"f{r + 1}_hz" for r in range(n)]].to_numpy(float),
            res.natural_frequencies_hz,
            rtol=1e-9,
        )
        np.testing.assert_allclose(
            got[[f"zeta{r + 1}" for r in range(n)]].to_numpy(float),
            res.damping_ratios[:n],
            atol=1e-9,
            rtol=0,
        )
        np.testing.assert_allclose(
            got[[f"mass_frac{r + 1}" for r in range(n)]].to_numpy(float),
            res.effective_mass_fraction,
            atol=1e-9,
            rtol=0,
        )
        peak, peak_hz = frf(lin, "ee_z").peak()
        np.testing.assert_allclose(got["peak_ee_z"], peak, rtol=1e-9)
        # a true peak's frequency is no grid sample: the two paths agree to rounding
        np.testing.assert_allclose(got["peak_ee_z_hz"], peak_hz, rtol=1e-9)
        np.testing.assert_allclose(got["sag_m"], np.linalg.norm(static_sag(lin)), rtol=1e-9)


# --------------------------------------------------------------------------- robustness


def test_damaged_parts_are_recomputed_on_resume(paper, tmp_path, capsys):
    import pyarrow.parquet as pq

    plan = make_plan(paper, grid=GRID, chunk_size=6, fields="f,sag")
    out = tmp_path / "s"
    run_sweep(plan, out)
    truncated = out / "part-000002.parquet"
    data = truncated.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    short = out / "part-000004.parquet"  # readable, but fewer rows than the chunk
    pq.write_table(pq.read_table(short).slice(0, 2), short)
    assert done_chunks(out, plan) == {0, 1, 3, 5}
    assert done_chunks(out) == set(range(6))  # by name only; nothing deleted
    with pytest.raises(DataError, match="part-000002.parquet"):
        read_sweep(out)
    capsys.readouterr()
    result = run_sweep(plan, out, resume=True)
    assert (result.skipped, result.written) == (4, 2)
    err = capsys.readouterr().err
    assert "part-000002.parquet" in err and "part-000004.parquet" in err and "again" in err
    pd.testing.assert_frame_equal(read_sweep(out), in_memory(plan))
    assert read_manifest(out)["complete"] is True
    # --quiet says nothing
    truncated.write_bytes(b"PAR1")
    run_sweep(plan, out, resume=True, quiet=True)
    assert capsys.readouterr().err == ""
    pd.testing.assert_frame_equal(read_sweep(out), in_memory(plan))


def test_cli_map_on_damaged_directory_exits_2_with_one_line(tmp_path, capsys):
    out = tmp_path / "g"
    argv = ["sweep", "paper", "--grid", "theta2=-1:1:4,theta3=-1:1:3", "--fields", "f"]
    assert main(argv + ["--out", str(out), "--chunk", "5", "--quiet"]) == 0
    part = out / "part-000001.parquet"
    part.write_bytes(part.read_bytes()[:-20])
    png = str(tmp_path / "m.png")
    assert main(["map", str(out), "--x", "theta2", "--y", "theta3", "-o", png]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "part-000001.parquet" in err and "Traceback" not in err
    assert not os.path.exists(png)


def test_second_run_in_a_locked_directory_is_refused(paper, tmp_path, capsys):
    import fcntl

    plan = make_plan(paper, grid=GRID, chunk_size=6, fields="f")
    out = tmp_path / "s"
    run_sweep(plan, out, max_chunks=1)
    assert not (out / LOCK).exists()  # released and removed after the run
    other_tmp = out / ".part-000003.parquet.999.1.tmp"  # a running writer's temporary
    other_tmp.write_bytes(b"partial")
    fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another sweep holds the directory
        with pytest.raises(ArgumentError, match="another sweep is running") as err:
            run_sweep(plan, out, resume=True)
        assert err.value.field == "out"
        argv = ["sweep", "paper", "--grid", GRID, "--fields", "f", "--chunk", "6"]
        assert main(argv + ["--out", str(out), "--resume"]) == 2
        text = capsys.readouterr().err
        assert text.count("\n") == 1 and "another sweep is running" in text
        assert other_tmp.exists()  # its temporaries are left alone
    finally:
        os.close(fd)
    result = run_sweep(plan, out, resume=True)
    assert (result.skipped, result.written) == (1, 5) and not other_tmp.exists()
    pd.testing.assert_frame_equal(read_sweep(out), in_memory(plan))


def _slow_resume(plan, out, started):  # runs in a forked process
    import platvib.apps.sweep as sw

    real = sw.compute_chunk

    def slow(*a):
        started.set()
        time.sleep(0.3)
        return real(*a)

    sw.compute_chunk = slow
    run_sweep(plan, out, resume=True, progress=False)


@pytest.mark.slow
def test_concurrent_resumes_one_refused_other_completes(paper, tmp_path):
    plan = make_plan(paper, grid="theta2=-1:1:20", chunk_size=5, fields="f")
    out = tmp_path / "race"
    run_sweep(plan, out, max_chunks=1)
    ctx = multiprocessing.get_context("fork")
    started = ctx.Event()
    child = ctx.Process(target=_slow_resume, args=(plan, str(out), started))
    child.start()
    assert started.wait(60)
    with pytest.raises(ArgumentError, match="another sweep is running"):
        run_sweep(plan, out, resume=True)
    child.join()
    assert child.exitcode == 0
    pd.testing.assert_frame_equal(read_sweep(out), in_memory(plan))
    assert read_manifest(out)["complete"] is True


@pytest.mark.parametrize(
    ("extra", "match"),
    [(["--seed", "-1"], "--seed"), (["--scheduler", "nonsense"], "--scheduler")],
)
@pytest.mark.slow
def test_cli_bad_seed_or_scheduler_leave_dir_usable(tmp_path, capsys, extra, match):
    out = tmp_path / "d"
    argv = ["sweep", "paper", "--samples", "12", "--fields", "f", "--out", str(out)]
    assert main(argv + extra) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err and "Traceback" not in err
    assert not (out / MANIFEST).exists()
    assert main(argv + ["--seed", "2", "--quiet"]) == 0  # the corrected command runs
    assert len(read_sweep(out)) == 12


@pytest.fixture(scope="module")
def process_cluster():
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=True,
            protocol="tcp",
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def _redirect_parts(elsewhere):  # runs on the Dask worker: write parts into another directory
    import platvib.apps.sweep as sw

    real = sw.__dict__.setdefault("_real_run_chunk", sw.run_chunk)
    if elsewhere is None:
        sw.run_chunk = real
    else:
        sw.run_chunk = lambda plan, out, i: real(plan, elsewhere, i)


@pytest.mark.slow
def test_dask_worker_in_another_directory_with_relative_out(
    paper, tmp_path, monkeypatch, process_cluster
):
    client = process_cluster
    other = tmp_path / "worker_cwd"
    other.mkdir()
    client.run(os.chdir, str(other))
    monkeypatch.chdir(tmp_path)
    plan = make_plan(paper, samples=60, seed=8, chunk_size=20, fields="f")
    result = run_sweep(plan, "rel", scheduler=client)
    assert result.written == 3 and os.path.isabs(result.out)
    pd.testing.assert_frame_equal(read_sweep(tmp_path / "rel"), in_memory(plan))
    assert os.listdir(other) == []


@pytest.mark.slow
def test_dask_workers_that_do_not_see_the_directory(paper, tmp_path, process_cluster):
    client = process_cluster
    elsewhere = tmp_path / "elsewhere"  # what a worker on another host would write into
    elsewhere.mkdir()
    plan = make_plan(paper, samples=60, seed=8, chunk_size=20, fields="f")
    out = tmp_path / "d"
    client.run(_redirect_parts, str(elsewhere))
    try:
        with pytest.raises(DataError, match="do not see this directory.*shared file system"):
            run_sweep(plan, out, scheduler=client)
    finally:
        client.run(_redirect_parts, None)
    doc = read_manifest(out)
    assert doc["complete"] is False and doc["chunks"] == []
    result = run_sweep(plan, out, resume=True, scheduler=client)
    assert result.written == 3
    pd.testing.assert_frame_equal(read_sweep(out), in_memory(plan))


# --------------------------------------------------------------------------- part checksums


def _flip_inside_data_pages(path, column: str) -> None:
    """Flip one byte inside a column's data pages so that the file still reads (other values).

    Tries the bytes of the column chunk in order until pyarrow decodes the file without an
    error and the column's values differ: the damage a footer check cannot see.
    """
    import pyarrow.parquet as pq

    original = path.read_bytes()
    good = pq.read_table(path).column(column).to_numpy()
    meta = pq.ParquetFile(path).metadata.row_group(0)
    chunk = next(
        meta.column(j) for j in range(meta.num_columns) if meta.column(j).path_in_schema == column
    )
    start = chunk.data_page_offset
    for offset in range(start + chunk.total_compressed_size - 1, start, -1):
        data = bytearray(original)
        data[offset] ^= 0x40
        path.write_bytes(bytes(data))
        try:
            got = pq.read_table(path).column(column).to_numpy()
        except Exception:
            continue
        if got.shape == good.shape and not np.array_equal(got, good, equal_nan=True):
            return
    raise AssertionError("no byte of the column chunk gives a readable, changed file")


def test_flipped_bytes_in_data_pages_are_refused_on_read_and_recomputed_on_resume(
    paper, tmp_path, capsys
):
    from platvib.apps.sweep_store import _part_rows

    plan = make_plan(paper, grid=GRID, chunk_size=6, fields="f")
    out = tmp_path / "s"
    run_sweep(plan, out)
    part = out / "part-000003.parquet"
    _flip_inside_data_pages(part, "f4_hz")
    assert _part_rows(part) == 6  # the footer is intact: a footer check keeps this part
    assert done_chunks(out, plan) == {0, 1, 2, 4, 5}
    with pytest.raises(DataError, match=r"part-000003.parquet.*checksum"):
        read_sweep(out)
    assert main(["map", str(out), "--x", "theta2", "--y", "theta3", "-o", str(tmp_path / "m.png")])
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "part-000003.parquet" in err and "--resume" in err
    result = run_sweep(plan, out, resume=True)
    assert (result.skipped, result.written) == (5, 1)
    assert "part-000003.parquet" in capsys.readouterr().err
    pd.testing.assert_frame_equal(read_sweep(out), in_memory(plan))


def test_stray_part_files_are_refused_on_read_and_deleted_on_resume(paper, tmp_path, capsys):
    import shutil

    plan = make_plan(paper, samples=60, seed=3, chunk_size=10, fields="f")  # 6 chunks
    out = tmp_path / "s"
    run_sweep(plan, out)
    shutil.copy(out / "part-000001.parquet", out / "part-000006.parquet")  # beyond the plan
    assert len(pd.read_parquet(out)) == 70  # what a reader of the directory would get
    with pytest.raises(DataError, match="not parts of this sweep"):
        read_sweep(out)
    shutil.copy(out / "part-000001.parquet", out / "part-000004.parquet")  # the wrong chunk
    assert done_chunks(out, plan) == {0, 1, 2, 3, 5}
    result = run_sweep(plan, out, resume=True)
    assert (result.skipped, result.written) == (5, 1)
    err = capsys.readouterr().err
    assert "part-000006.parquet" in err and "stray" in err and "holds chunk 1" in err
    assert not (out / "part-000006.parquet").exists()
    pd.testing.assert_frame_equal(read_sweep(out), in_memory(plan))
    # a Parquet file of another name is the user's: refused, not deleted
    shutil.copy(out / "part-000001.parquet", out / "extra.parquet")
    with pytest.raises(DataError, match="extra.parquet"):
        read_sweep(out)
    with pytest.raises(ArgumentError, match="extra.parquet.*remove"):
        run_sweep(plan, out, resume=True)
    assert (out / "extra.parquet").exists()


def test_part_of_another_seed_with_the_same_rows_is_refused_and_recomputed(paper, tmp_path, capsys):
    import shutil

    mine = make_plan(paper, samples=40, seed=1, chunk_size=10, fields="f")
    other = make_plan(paper, samples=40, seed=2, chunk_size=10, fields="f")
    run_sweep(mine, tmp_path / "a")
    run_sweep(other, tmp_path / "b")
    shutil.copy(tmp_path / "b" / "part-000002.parquet", tmp_path / "a" / "part-000002.parquet")
    with pytest.raises(DataError, match=r"part-000002.parquet.*another sweep"):
        read_sweep(tmp_path / "a")
    result = run_sweep(mine, tmp_path / "a", resume=True)
    assert (result.skipped, result.written) == (3, 1)
    assert "another sweep" in capsys.readouterr().err
    pd.testing.assert_frame_equal(read_sweep(tmp_path / "a"), in_memory(mine))
    # columns read alone are verified too
    got = read_sweep(tmp_path / "a", columns=["f1_hz"])
    assert list(got.columns) == ["point", "f1_hz"]
    with pytest.raises(DataError, match="no column 'nope'"):
        read_sweep(tmp_path / "a", columns=["nope"])


# --------------------------------------------------------------------------- frictions


def test_map_of_a_random_sweep_says_not_a_grid_before_pivoting():
    from platvib.plot.maps import grid_table

    rng = np.random.default_rng(0)  # 200k sampled rows: a pivot would have 4e10 cells
    table = pd.DataFrame(rng.random((200_000, 3)), columns=["theta2", "theta3", "f1_hz"])
    with pytest.raises(DataError, match=r"not a grid sweep over \(theta2, theta3\)"):
        grid_table(table, "theta2", "theta3", "f1_hz")


def test_map_of_a_joint_that_was_not_swept_names_the_swept_ones(tmp_path, capsys):
    out = tmp_path / "g"
    argv = ["sweep", "paper", "--grid", "theta2=-1:1:3,theta3=-1:1:3", "--fields", "f"]
    assert main(argv + ["--out", str(out), "--quiet"]) == 0
    png = str(tmp_path / "m.png")
    assert main(["map", str(out), "--x", "theta2", "--y", "theta4", "-o", png]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'theta4' was not swept" in err
    assert "theta2, theta3" in err and "--agg" not in err
    from platvib.plot.maps import grid_table

    with pytest.raises(ArgumentError, match="not swept"):
        grid_table(read_sweep(out), "theta2", "theta4", "f1_hz")


def test_ctrl_c_on_a_sweep_says_resume_continues_it(tmp_path, capsys, monkeypatch):
    import platvib.apps.sweep as sw

    real = sw.compute_chunk

    def interrupted(plan, index):
        if index == 2:
            raise KeyboardInterrupt
        return real(plan, index)

    monkeypatch.setattr(sw, "compute_chunk", interrupted)
    out = tmp_path / "c"
    argv = ["sweep", "paper", "--grid", "theta2=-1:1:4,theta3=-1:1:5", "--fields", "f"]
    argv += ["--chunk", "4", "--out", str(out), "--quiet"]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "2 of 5 parts" in err and "--resume" in err
    monkeypatch.setattr(sw, "compute_chunk", real)
    assert main(argv + ["--resume"]) == 0
    plan = make_plan(load_model("paper"), grid="theta2=-1:1:4,theta3=-1:1:5", fields="f")
    pd.testing.assert_frame_equal(read_sweep(out), in_memory(plan))


# --------------------------------------------------------------------------- reserved columns


@pytest.mark.parametrize("name", ["f1_hz", "f12_hz", "zeta2", "mass_frac1", "peak_ee_z", "sag_m"])
def test_a_joint_named_like_a_sweep_column_is_refused_at_load_time(tmp_path, name):
    from platvib.model.spec import BUILTIN_DIR

    text = (BUILTIN_DIR / "paper.toml").read_text()
    assert 'name = "theta1"' in text
    text = text.replace('name = "theta1"', f'name = "{name}"', 1)
    file = tmp_path / "m.toml"
    file.write_text(text)
    assert main(["sweep", str(file), "--samples", "4", "--out", str(tmp_path / "o")]) == 2
    with pytest.raises(Exception, match=r"links\[0\].name.*column of sweep tables"):
        load_model(file)
    assert not (tmp_path / "o").exists()


def test_every_computed_sweep_column_is_reserved_and_no_joint_column_is():
    from platvib.model.names import reserved_reason
    from platvib.model.spec import builtin_models

    for model in builtin_models():
        spec = load_model(model)
        plan = make_plan(spec, samples=1)
        joints = set(spec.joint_names)
        computed = [c for c in plan.columns() if c not in joints]
        assert computed[0] == "point" and len(computed) > 5
        for column in computed:
            assert reserved_reason(column), (model, column)
        for joint in joints:
            assert reserved_reason(joint) is None, (model, joint)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("joint_units", []),
        ("columns", "f"),
        ("arguments", None),
        ("chunk_size", "6"),
        ("joint_units", {"theta2": 3}),
        ("chunks", [1]),
    ],
)
def test_a_manifest_field_of_the_wrong_type_is_one_line_for_map_and_resume(
    paper, tmp_path, capsys, key, value
):
    plan = make_plan(paper, grid=GRID, chunk_size=6, fields="f")
    out = tmp_path / "s"
    run_sweep(plan, out, max_chunks=1)
    doc = json.loads((out / MANIFEST).read_text())
    doc[key] = value
    (out / MANIFEST).write_text(json.dumps(doc))
    argv = ["sweep", "paper", "--grid", GRID, "--fields", "f", "--chunk", "6"]
    png = str(tmp_path / "m.png")
    map_argv = ["map", str(out), "--x", "theta2", "--y", "theta3", "-o", png]
    for cmd in (map_argv, argv + ["--out", str(out), "--resume"]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and MANIFEST in err and key in err, err


@pytest.mark.skipif(sys.platform == "win32", reason="process groups and SIGINT")
@pytest.mark.slow
def test_ctrl_c_on_workers_is_one_line_without_worker_tracebacks(tmp_path):
    """The terminal sends Ctrl-C to every process of the group: each idle worker printed a
    traceback (``call_queue.get``) above the one-line message."""
    import subprocess

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    for attempt in range(3):
        out = tmp_path / f"s{attempt}"
        argv = [sys.executable, "-m", "platvib", "sweep", "paper", "--grid", GRID]
        argv += ["--chunk", "1", "--workers", "2", "--out", str(out)]
        proc = subprocess.Popen(
            argv,
            stderr=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            text=True,
            start_new_session=True,
            env=env,
        )
        while not (out / MANIFEST).exists() and proc.poll() is None:
            time.sleep(0.01)
        time.sleep(0.05 * attempt)  # workers starting, idle, or busy
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:  # a hang: leave no process behind, then fail
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            pytest.fail("the interrupted sweep did not exit within 120 s")
        if proc.returncode == 0:
            continue  # finished before the signal
        assert proc.returncode == 130, err
        assert "Traceback" not in err and err.count("\n") == 1, err


def test_modes_that_cannot_be_computed_are_one_line_not_linalgerror(
    paper, tmp_path, capsys, monkeypatch
):
    """A sweep over coaxial massless links raised numpy's LinAlgError ("Eigenvalues did not
    converge") out of the batch engine: a PlatvibError naming the configurations now."""
    from platvib.errors import IllConditionedError

    def fails(*a, **k):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")

    engine = BatchEngine(paper)
    monkeypatch.setattr(np.linalg, "eigvalsh", fails)
    with pytest.raises(IllConditionedError, match="did not converge"):
        engine.evaluate(np.zeros((3, len(paper.joints))), ("f",))


def test_map_refuses_a_table_past_its_memory_cap(paper, tmp_path, capsys, monkeypatch):
    import platvib.cli.map as map_cli

    plan = make_plan(paper, grid=GRID, chunk_size=6, fields="f")
    out = tmp_path / "s"
    run_sweep(plan, out)
    monkeypatch.setattr(map_cli, "MAX_MAP_BYTES", 1e3)  # 35 rows of ~10 columns: past 1 kB
    argv = ["map", str(out), "--x", "theta2", "--y", "theta3", "-o", str(tmp_path / "m.png")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "GB" in err and "read_sweep" in err, err
    assert not (tmp_path / "m.png").exists()
