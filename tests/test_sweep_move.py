"""Payload as a sweep dimension and the move columns of ``sweep --move`` (issue 21, items 2, 6).

References: the Pinocchio linearisation of ``spec.with_payload`` (not the batch engine), the
move package's own per-pose function :func:`platvib.apps.move.plan_move`, and an independent
``solve_ivp`` of ``M q'' + C q' + K q = -b a(t)`` under a hand-built trapezoid.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes
from platvib.analysis.platform_input import platform_input_matrix
from platvib.apps.move import plan_move
from platvib.apps.sweep import run_sweep, sweep
from platvib.apps.sweep_move import MoveColumns, parse_move, payload_spec
from platvib.apps.sweep_plan import make_plan
from platvib.errors import ArgumentError, UnstableError
from platvib.model.names import reserved_reason
from platvib.model.payload import Payload, point_payload
from platvib.model.spec import load_model

MOVE = "x:1:0.5:1"  # 0.5 s at 1 m/s^2, 1.5 s at 0.5 m/s, 0.5 s at -1 m/s^2: 2.5 s


@pytest.fixture(scope="module")
def rigid():
    return load_model("paper").rigid()


def _engine_matrices(spec, mass, q):
    from platvib.analysis.batch import BatchEngine

    engine = BatchEngine(payload_spec(spec, mass))
    return engine.matrices(q), engine.free_idx


@pytest.mark.parametrize("variant", ["rigid", "isolated"])
def test_payload_rows_match_linearize_of_with_payload(variant):
    base = load_model("paper")
    base = base.rigid() if variant == "rigid" else base
    # a payload with its own CoM and inertia: the swept mass keeps the CoM, scales the inertia
    own = Payload(mass=2.0, com=(0.01, -0.02, 0.05), inertia=(0.01, 0.02, 0.015, 1e-3, 0, 2e-3))
    spec = base.with_payload(own)
    rng = np.random.default_rng(3)
    q = np.array(spec.configuration(None, None)) + rng.uniform(-1, 1, (3, 6))
    for mass in (0.0, 1.5, 4.0):
        mats, fi = _engine_matrices(spec, mass, q)
        ref_spec = spec.with_payload(point_payload(mass, own)) if mass else base
        for i, qi in enumerate(q):
            lin = linearize(ref_spec, list(qi))
            scale = np.max(np.abs(lin.M_full))
            assert np.max(np.abs(mats.M_full[i] - lin.M_full)) <= 1e-12 * scale
            k = mats.K_full[i][np.ix_(fi, fi)]
            assert np.max(np.abs(k - lin.K)) <= 1e-12 * np.max(np.abs(lin.K))
            jac = mats.tool_jacobian[i][:, fi]
            assert np.max(np.abs(jac - lin.tool_jacobian)) <= 1e-12 * np.max(np.abs(jac))
    # and the sweep's rows are those engines' rows, payload column included
    table = sweep(spec, grid="payload=0:4:3,theta2=-1:1:2", fields="f", q=list(q[0]))
    assert list(table["payload"]) == [0, 0, 2, 2, 4, 4]
    for _, row in table.iterrows():
        qi = [row[n] for n in spec.joint_names]
        m = row["payload"]
        ref = modes(linearize(spec.with_payload(point_payload(m, own)) if m else base, qi))
        got = np.array([row[f"f{r + 1}_hz"] for r in range(ref.natural_frequencies_hz.size)])
        np.testing.assert_allclose(got, ref.natural_frequencies_hz, rtol=1e-9)


def test_point_mass_when_the_model_has_none(rigid):
    spec = payload_spec(rigid, 3.0)
    assert spec.payload.mass == 3.0 and spec.payload.com == (0.0, 0.0, 0.0)
    assert payload_spec(rigid, 0.0).payload is None


def test_more_payload_never_raises_a_frequency(rigid):
    """Without gravity K does not depend on the payload and M grows (PSD): every f_r falls."""
    table = sweep(rigid, grid="payload=0:5:6,theta2=-2:2:5", fields="f", gravity=False)
    for _, group in table.groupby("theta2"):
        f = group.sort_values("payload")[[f"f{r}_hz" for r in range(1, 7)]].to_numpy()
        assert np.all(np.diff(f, axis=0) <= 1e-9 * f[:-1])
        assert np.all(np.diff(f[:, 0]) < 0)  # and the first mode strictly


def _trapezoid(t):
    """The unshaped move by hand (MOVE: 0.5 s at +1, cruise to 2.0 s, 0.5 s at -1) [m/s^2]."""
    return np.where(t < 0.5, 1.0, np.where(t < 2.0, 0.0, np.where(t < 2.5, -1.0, 0.0)))


def _residual_ivp(lin, t_after=1.0):
    """Peak |J q| over ee_x/y/z after the trapezoid ends: solve_ivp (DOP853) segment by
    segment, sampled every 0.1 ms."""
    m, c, k = lin.M, lin.C, lin.K
    b = platform_input_matrix(lin)[:, 0]
    n = m.shape[0]
    minv = np.linalg.inv(m)
    a_mat = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ c]])
    load = np.concatenate([np.zeros(n), -minv @ b])

    def solve(x, t0, t1, a, t_eval=None):
        return solve_ivp(
            lambda t, x: a_mat @ x + load * a, (t0, t1), x, method="DOP853",
            rtol=1e-7, atol=1e-12, t_eval=t_eval,
        )  # fmt: skip

    x = np.zeros(2 * n)
    for t0, t1, a in ((0, 0.5, 1.0), (0.5, 2.0, 0.0), (2.0, 2.5, -1.0)):
        x = solve(x, t0, t1, a).y[:, -1]
    ts = np.arange(0, t_after, 1e-4)  # sampled peak: within (2 pi f1 dt)^2 / 8 = 5e-6
    y = lin.tool_jacobian @ solve(x, 0, t_after, 0.0, ts).y[:n]
    return float(np.max(np.abs(y)))


@pytest.mark.slow
def test_move_columns_against_plan_move_and_solve_ivp(rigid):
    q0 = [0.3, -1.0, 1.2, -0.6, 1.1, 0.4]
    table = sweep(rigid, grid="payload=0:2:2,theta2=-1:1:2", fields="f", q=q0, move=MOVE)
    assert len(table) == 4
    for i in (0, 3):  # unloaded and loaded, two poses
        row = table.iloc[i]
        spec = payload_spec(rigid, row["payload"])
        lin = linearize(spec, [row[n] for n in rigid.joint_names])
        own = plan_move(lin, "x", distance=1, vmax=0.5, amax=1, shaper="zvd",
                        compare_jerk_limited=False)  # fmt: skip
        # the sweep's stacked path (residuals_at_poses) is plan_move's to about 1e-10; the
        # shaped residual, a small remainder, to 1e-9 of the unshaped one
        unshaped = np.max(own.unshaped_residual)
        assert row["move_residual_m"] == pytest.approx(unshaped, rel=1e-9)
        assert row["move_residual_shaped_m"] == pytest.approx(
            np.max(own.residual), rel=1e-9, abs=1e-9 * unshaped
        )
        assert row["move_time_s"] == pytest.approx(own.move_time_s, rel=1e-12)
        ref = _residual_ivp(lin)
        assert row["move_residual_m"] == pytest.approx(ref, rel=1e-4)
        # ZVD on the modes at the pose: the shaped residual is a small part of the unshaped
        assert row["move_residual_shaped_m"] < 0.05 * row["move_residual_m"]
        assert row["move_time_s"] > 2.5


def test_resume_equals_one_run_and_manifest_records_move(rigid, tmp_path):
    kw = dict(grid="payload=0:3:2,theta2=-1:1:3", fields="f", q=[0.3, -1, 1.2, -0.6, 1.1, 0.4])
    plan = make_plan(rigid, **kw, chunk_size=2, move=parse_move(MOVE))
    out = tmp_path / "sw"
    first = run_sweep(plan, out, max_chunks=1)
    assert first.written == 1
    second = run_sweep(plan, out, resume=True)
    assert second.skipped == 1 and second.written == plan.n_chunks - 1
    from platvib.apps.sweep import read_sweep

    resumed = read_sweep(out)
    run_sweep(plan, tmp_path / "whole")  # the same plan uninterrupted
    whole = read_sweep(tmp_path / "whole")
    assert list(resumed.columns) == plan.columns() == list(whole.columns)
    np.testing.assert_array_equal(resumed.to_numpy(), whole.to_numpy())
    manifest = json.loads((out / "_manifest.json").read_text())
    assert manifest["arguments"]["move"] == {
        "axis": "x", "distance": 1.0, "vmax": 0.5, "amax": 1.0, "shaper": "zvd",
        "robustness": 0.2, "tolerance": 1e-4,
    }  # fmt: skip
    # another move is another sweep: refused on resume
    other = make_plan(rigid, **kw, chunk_size=2, move=parse_move("x:2:0.5:1"))
    with pytest.raises(ArgumentError):
        run_sweep(other, out, resume=True)


def test_map_over_payload_with_units(rigid, tmp_path, capsys):
    from platvib.cli.main import main
    from platvib.plot.maps import column_unit

    out = tmp_path / "sw"
    sweep(rigid, out=out, grid="payload=0:4:3,theta2=-1:1:3", fields="f")
    png = tmp_path / "m.png"
    argv = ["map", str(out), "--x", "theta2", "--y", "payload", "--value", "f1_hz"]
    assert main([*argv, "-o", str(png), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["shape"] == [3, 3] and png.stat().st_size > 0
    assert column_unit("payload") == "kg"
    assert column_unit("move_residual_m") == column_unit("move_residual_shaped_m") == "m"
    assert column_unit("move_time_s") == "s"


def test_bad_input_and_reserved_names(rigid, capsys):
    from platvib.cli.main import main

    for text in ("x:0:1:1", "x:1:-1:1", "x:1:1:0", "q:1:1:1", "x:1:1"):
        with pytest.raises(ArgumentError):
            parse_move(text)
    with pytest.raises(ArgumentError):
        MoveColumns("x", 1, 1, 1, shaper="nope")
    for grid in ("payload=-1:1:3", "payload=3", "payload=0:1:2,payload=0:2:2"):
        with pytest.raises(ArgumentError):
            make_plan(rigid, grid=grid)
    rc = main(["sweep", "paper", "--grid", "theta2=2", "--move", "x:0:1:1", "--out", "/nonexist"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--move" in err and len(err.strip().splitlines()) == 1
    for name in ("payload", "move_residual_m", "move_residual_shaped_m", "move_time_s"):
        assert reserved_reason(name) is not None


def test_a_statically_unstable_pose_gets_nan_move_columns_and_the_others_their_own():
    """A soft shoulder under gravity: the arm leaning one way is statically unstable (K not
    positive definite), a mode that does not decay has no residual: NaN there (plan_move
    itself refuses such a pose), and the stable rows keep plan_move's figures."""
    import dataclasses

    from platvib.apps.sweep_move import move_values

    spec = load_model("paper").rigid()
    links = list(spec.links)
    soft = dataclasses.replace(links[1], stiffness=links[1].stiffness * 1e-4)
    spec = dataclasses.replace(spec, links=(links[0], soft, *links[2:]))
    q = np.array([[0.0, 1.2, 0.0, 0.0, 0.0, 0.0], [0.0, -1.2, 0.0, 0.0, 0.0, 0.0]])
    k_min = [np.linalg.eigvalsh(linearize(spec, list(qi)).K)[0] for qi in q]
    assert k_min[0] > 0 > k_min[1], k_min  # the premise: one stable pose, one not
    with pytest.raises(UnstableError, match="statically unstable.*gravity stiffness"):
        plan_move(linearize(spec, list(q[1])), "x", distance=1, vmax=0.5, amax=1,
                  shaper="zvd", compare_jerk_limited=False)  # fmt: skip
    for shaper in ("zvd", "auto"):
        move = MoveColumns("x", 1.0, 0.5, 1.0, shaper)
        cols = move_values(spec, q, move)
        assert all(np.isnan(cols[name][1]) for name in cols)
        own = plan_move(linearize(spec, list(q[0])), "x", distance=1, vmax=0.5, amax=1,
                        shaper=shaper, compare_jerk_limited=False)  # fmt: skip
        unshaped = np.max(own.unshaped_residual)
        assert cols["move_residual_m"][0] == pytest.approx(unshaped, rel=1e-9)
        assert cols["move_residual_shaped_m"][0] == pytest.approx(
            np.max(own.residual), rel=1e-9, abs=1e-9 * unshaped
        )
        assert cols["move_time_s"][0] == pytest.approx(own.move_time_s, rel=1e-12)
