"""``platvib move``: the binding JSON keys, the profile's promises, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import platvib
from platvib.cli.main import main


def _run(capsys, *argv):
    status = main(list(argv))
    out = capsys.readouterr()
    return status, out.out, out.err


@pytest.fixture(scope="module")
def doc():
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["move", "--distance", "0.8", "--vmax", "0.6", "--amax", "1.8", "--json"]) == 0
    return json.loads(buf.getvalue())


def test_binding_keys(doc):
    for key in ("profile", "move_time_s", "residual", "settle_time_s", "shaper", "warnings"):
        assert key in doc
    assert set(doc["profile"]) >= {"time_s", "acceleration_m_s2"}
    assert set(doc["residual"]) == {"ee_x_m", "ee_y_m", "ee_z_m"}
    assert set(doc["shaper"]) >= {"times_s", "amplitudes", "modes_hz"}
    assert sum(doc["shaper"]["amplitudes"]) == pytest.approx(1.0, abs=1e-12)


def test_profile_is_rest_to_rest_within_the_limits(doc):
    t = np.array(doc["profile"]["time_s"])
    a = np.array(doc["profile"]["acceleration_m_s2"])
    assert np.max(np.diff(t)) <= 1e-3 + 1e-12 and np.all(np.diff(t) >= 0)
    assert t[-1] == pytest.approx(doc["move_time_s"], abs=1e-12)
    # integrate the piecewise-linear samples exactly (trapezoid for v, Simpson-exact for x)
    h = np.diff(t)
    v = np.concatenate([[0.0], np.cumsum(h * (a[1:] + a[:-1]) / 2)])
    x = np.concatenate([[0.0], np.cumsum(v[:-1] * h + h * h * (2 * a[:-1] + a[1:]) / 6)])
    assert x[-1] == pytest.approx(0.8, abs=1e-9)
    assert abs(v[-1]) < 1e-9 and a[0] == 0 and a[-1] == 0
    assert np.max(np.abs(a)) <= 1.8 * (1 + 1e-12)
    assert np.max(np.abs(v)) <= 0.6 * (1 + 1e-9)


@pytest.mark.slow
def test_residual_against_solve_ivp_of_the_json_profile(doc):
    """The JSON's residual from the JSON's own profile, integrated by solve_ivp."""
    from platvib.analysis.linear import linearize
    from platvib.analysis.platform_input import platform_input_matrix
    from platvib.model.spec import load_model

    lin = linearize(load_model("paper"))
    b = platform_input_matrix(lin)[:, 0]
    t = np.array(doc["profile"]["time_s"])
    a = np.array(doc["profile"]["acceleration_m_s2"])
    n = lin.n
    minv = np.linalg.inv(lin.M)

    def rhs(time, x):
        u = np.interp(time, t, a) if time <= t[-1] else 0.0
        return np.concatenate([x[n:], minv @ (-lin.C @ x[n:] - lin.K @ x[:n] - b * u)])

    sol = solve_ivp(
        rhs, (0, t[-1]), np.zeros(2 * n), method="DOP853", rtol=1e-10, atol=1e-14, max_step=5e-4
    )
    tail = solve_ivp(
        rhs,
        (t[-1], t[-1] + 2.0),
        sol.y[:, -1],
        method="DOP853",
        rtol=1e-10,
        atol=1e-14,
        dense_output=True,
    )
    tau = np.linspace(t[-1], t[-1] + 2.0, 200001)
    ref = np.max(np.abs(lin.tool_jacobian @ tail.sol(tau)[:n]), axis=1)
    got = np.array([doc["residual"][k] for k in ("ee_x_m", "ee_y_m", "ee_z_m")])
    unshaped = max(doc["unshaped"]["residual"].values())
    # solve_ivp's own error on the shaped record (max_step 0.5 ms, rtol 1e-10) is far under
    # 1e-4 of the unshaped residual
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-4 * unshaped)


def test_acceptance_figures_in_the_json(doc):
    rob = doc["robustness"]
    assert rob["factors"][0] == pytest.approx(0.8) and rob["factors"][-1] == pytest.approx(1.2)
    assert rob["meets"]
    added = doc["move_time_s"] - doc["unshaped_move_time_s"]
    assert added <= 1.5 / min(doc["shaper"]["modes_hz"])


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--distance", "0", "--vmax", "1", "--amax", "1"], "--distance"),
        (["--distance", "1", "--vmax", "0", "--amax", "1"], "--vmax"),
        (["--distance", "1", "--vmax", "1", "--amax=-2"], "--amax"),
        (["--distance", "1", "--vmax", "1", "--amax", "1", "--payload=-3"], "--payload"),
        (["--distance", "1", "--amax", "1"], "--vmax"),
        (["--distance", "1", "--vmax", "1", "--amax", "1", "--move-to", "nonsense"], "--move-to"),
        (["--bump", "0.01,0.1", "--speed", "1", "--simulate"], "--simulate"),
    ],
)
def test_bad_input_one_line_exit_2(capsys, argv, field):
    status, out, err = _run(capsys, "move", *argv)
    assert status == 2 and out == "" and err.count("\n") == 1 and field in err


def test_bad_csv_profiles(capsys, tmp_path):
    path = tmp_path / "p.csv"
    t = np.arange(0, 1.0001, 0.001)
    path.write_text(
        "time_s,acceleration_m_s2\n" + "\n".join(f"{x:.4f},{np.sin(np.pi * x):.12f}" for x in t)
    )
    status, _, err = _run(capsys, "move", "--profile", str(path))
    assert status == 2 and "does not end at rest" in err and err.count("\n") == 1
    path.write_text("time_s,acceleration_m_s2\n0,0\n0.2,1\n0.4,0\n0.6,-1\n0.8,0\n")
    status, _, err = _run(capsys, "move", "--profile", str(path))
    assert status == 2 and "gap" in err and err.count("\n") == 1
    t = np.arange(0, 2.0001, 0.001)
    path.write_text(
        "time_s,acceleration_m_s2\n" + "\n".join(f"{x:.4f},{np.sin(np.pi * x):.12f}" for x in t)
    )
    status, out, err = _run(capsys, "move", "--profile", str(path), "--json", "--shaper", "none")
    assert status == 0
    assert json.loads(out)["move_time_s"] == pytest.approx(2.0)


@pytest.mark.slow
def test_samples_table_and_plot(capsys, tmp_path):
    png = tmp_path / "m.png"
    status, out, _ = _run(
        capsys,
        "move",
        "--distance",
        "0.5",
        "--vmax",
        "0.5",
        "--amax",
        "1",
        "--samples",
        "2",
        "--shaper",
        "zvd",
        "--plot",
        str(png),
    )
    assert status == 0 and png.stat().st_size > 0
    assert "worst: pose" in out


def test_bump_command(capsys):
    status, out, _ = _run(capsys, "move", "--bump", "0.01,0.1", "--speed", "1", "--json")
    assert status == 0
    doc = json.loads(out)
    for key in ("peak", "rms", "residual", "settle_time_s", "time_s", "values", "input_end_s"):
        assert key in doc
    assert doc["peak"]["ee_z"] >= max(abs(v) for v in doc["values"]["ee_z"])
    for argv, field in (
        (["--bump", "0.01,0.1"], "--speed"),
        (["--bump", "0.01,0", "--speed", "1"], "--bump"),
        (["--bump", "0.01,0.1", "--speed", "0"], "--speed"),
    ):
        status, out, err = _run(capsys, "move", *argv)
        assert status == 2 and out == "" and err.count("\n") == 1 and field in err


@pytest.mark.parametrize("flag, head", [("--profile", "time_s,acceleration_m_s2"), ("--road", "")])
def test_a_ragged_csv_is_one_line(capsys, tmp_path, flag, head):
    """Found by the fuzzer: a row with one cell made numpy's reader say so on two lines."""
    rows = [head] if head else []
    rows += ["0,0", "0.005,1", "0.01", "0.015,0"]
    path = tmp_path / "x.csv"
    path.write_text("\n".join(rows) + "\n")
    argv = ["move", "paper", flag, str(path)] + (["--speed", "1"] if flag == "--road" else [])
    status, _, err = _run(capsys, *argv)
    assert status == 2
    assert err.count("\n") == 1 and "x.csv" in err and "columns" in err


def test_a_road_of_astronomical_length_is_refused(capsys, tmp_path):
    """Found by the fuzzer: distances scaled by 1e300 reached numpy's empty-array ValueError."""
    path = tmp_path / "r.csv"
    rows = ["distance_m,height_m", "0,0", "2e297,0.01", "4e297,0"]
    path.write_text("\n".join(rows) + "\n")
    status, _, err = _run(capsys, "move", "paper", "--road", str(path), "--speed", "1")
    assert status == 2 and err.count("\n") == 1 and "r.csv" in err and "long" in err
    path.write_text("distance_m,height_m\n0,0\n0.5,inf\n1,0\n")
    status, _, err = _run(capsys, "move", "paper", "--road", str(path), "--speed", "1")
    assert status == 2 and "not finite" in err


def test_html_over_a_bump(capsys, tmp_path):
    """Found by the fuzzer: --html with --bump/--road exited 0 and wrote nothing."""
    import re

    html = tmp_path / "b.html"
    status, _, _ = _run(
        capsys, "move", "paper", "--bump", "0.01,0.1", "--speed", "1", "--html", str(html)
    )
    assert status == 0
    text = html.read_text(encoding="utf-8")
    body = re.search(r'<script type="application/json" id="[^"]*">(.*?)</script>', text, re.S)
    assert json.loads(body.group(1))["input"] == "bump"


@pytest.mark.parametrize(
    "argv, field",
    [
        # a 2e6 s move: its 1 ms profile alone would be 2e9 samples (15 GB seen)
        (["--distance", "1e6", "--vmax", "0.5", "--amax", "1"], "--distance"),
        # a settle tolerance of 1e-300 m: a settle grid without end (1.3 GB on a soft mount)
        (
            ["--distance", "0.5", "--vmax", "0.5", "--amax", "1", "--tolerance", "1e-300"],
            "--tolerance",
        ),
        (["--bump", "0.01,0.1", "--speed", "1e-9"], "--speed"),
        (["--bump", "0.01,0.1", "--speed", "1", "--tolerance", "1e-300"], "--tolerance"),
    ],
)
def test_unbounded_cost_is_refused(capsys, argv, field):
    """Found by the fuzzer: accepted values whose work had no bound in time or memory."""
    status, _, err = _run(capsys, "move", "paper", *argv, "--shaper", "zv")
    assert status == 2 and err.count("\n") == 1 and field in err


@pytest.mark.parametrize("value", ["1e300", "inf", "1e-300"])
def test_a_profile_of_astronomical_acceleration_is_refused(capsys, tmp_path, value):
    """Found by the fuzzer: accelerations scaled by 1e300 or 1e-300 reached numpy's
    empty-array error."""
    path = tmp_path / "p.csv"
    rows = ["time_s,acceleration_m_s2", "0,0", f"0.005,{value}", "0.01,0"]
    path.write_text("\n".join(rows) + "\n")
    status, _, err = _run(capsys, "move", "paper", "--profile", str(path), "--shaper", "zv")
    assert status == 2 and err.count("\n") == 1 and "p.csv" in err and "--profile" in err


@pytest.mark.slow
def test_shaping_a_dense_profile_has_bounded_memory():
    """Found by the fuzzer: a 300-sample --profile under a 256-impulse shaper took 1.6 GB
    (every copy at every knot at once). The shaped profile is still the sum of the shifted
    copies (checked by np.interp at random times, off the breakpoints)."""
    import tracemalloc

    from platvib.apps.move.profiles import Profile, shaped

    t = np.arange(301) * 0.005
    a = np.sin(np.pi * t / 1.5) * np.cos(7 * t)
    a[0] = a[-1] = 0.0
    rng = np.random.default_rng(0)
    times = np.sort(rng.uniform(0, 0.4, 256))
    times[0] = 0.0
    amps = rng.uniform(0, 1, 256)
    amps /= amps.sum()
    tracemalloc.start()
    out = shaped(Profile(time_s=t, acceleration=a), times, amps)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 100e6, peak  # all copies at once: 256 x 77k knots x 8 B x several arrays
    x = rng.uniform(0, t[-1] + times[-1], 200)
    want = sum(w * np.interp(x - s, t, a, left=0.0, right=0.0) for s, w in zip(times, amps))
    np.testing.assert_allclose(np.interp(x, out.time_s, out.acceleration), want, atol=1e-12)


def test_a_joint_far_softer_than_the_rest_is_one_line_not_terabytes(tmp_path, capsys):
    """Found by the fuzzer: a joint stiffness of 1e-5 N m/rad beside kHz modes made the
    residual's peak search allocate 2.5 TiB (the process was killed at 23 GB). Under gravity
    that pose is statically unstable, which is now said first, in one line. Without gravity
    and with the joint's damping ratio 1e-6, the mode is stable and decays over 2e6 s: the
    search's grid is bounded and said so, in one line (beside the unit warnings)."""
    text = (Path(platvib.__file__).parent / "model" / "builtin" / "paper.toml").read_text()
    assert "stiffness = 10000.0" in text
    head, *rest = text.split("stiffness = 10000.0")  # theta1 ... theta5: the fuzzer's theta5
    assert len(rest) == 5
    soft = "stiffness = 10000.0".join([head, *rest[:4]]) + "stiffness = 1e-05" + rest[4]
    path = tmp_path / "soft.toml"
    path.write_text(soft)
    argv = ["move", str(path), "--distance", "0.5", "--vmax", "0.5", "--amax", "1", "--json"]
    status, _, err = _run(capsys, *argv)
    assert status == 2 and err.count("\n") == 1 and "statically unstable" in err, err
    slow = tmp_path / "slow.toml"
    head5, tail5 = soft.rsplit("stiffness = 1e-05", 1)
    slow.write_text(head5 + "stiffness = 1e-05" + tail5.replace("0.1", "1e-6", 1))
    argv[1] = str(slow)
    status, _, err = _run(capsys, *argv, "--no-gravity")
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert status == 2 and len(errors) == 1 and "samples" in errors[0], err
    assert "Traceback" not in err


def test_samples_on_a_soft_shoulder_report_the_unstable_poses(capsys, tmp_path):
    """A shoulder 1e-4 as stiff (theta2 1 N m/rad) is statically unstable at about half of
    its poses under gravity: those rows say so (no residual), the worst is among the stable
    ones, a warning counts them; the move at such a pose is one line naming the cause, exit 2
    (it was 'a mode does not decay ... stiffness in other units?')."""
    from platvib.model.spec import BUILTIN_DIR

    text = (BUILTIN_DIR / "paper.toml").read_text()
    head, tail = text.split('name = "theta2"', 1)
    soft = head + 'name = "theta2"' + tail.replace("stiffness = 10000.0", "stiffness = 1.0", 1)
    assert soft != text
    model = tmp_path / "soft.toml"
    model.write_text(soft)
    argv = ["move", str(model), "--q=0,1.2,0,0,0,0", "--distance", "0.5", "--vmax", "0.5"]
    argv += ["--amax", "1"]  # the move at a stable pose, then the samples
    status, out, err = _run(capsys, *argv, "--samples", "8", "--shaper", "zvd", "--json")
    assert status == 0, err
    samples = json.loads(out)["samples"]
    flags = [row["statically_unstable"] for row in samples["table"]]
    assert any(flags) and not all(flags), flags
    for row in samples["table"]:
        assert (row["residual_m"] is None) == row["statically_unstable"]
    assert not samples["table"][samples["worst"]]["statically_unstable"]
    assert any("statically unstable" in w for w in json.loads(out)["warnings"])
    status, out, _ = _run(capsys, *argv, "--samples", "8", "--shaper", "zvd")
    assert status == 0 and "statically unstable (K not positive definite)" in out
    argv[2] = "--q=0,-1.2,0,0,0,0"
    status, out, err = _run(capsys, *argv)
    assert status == 2 and out == "" and err.count("\n") == 1
    assert "statically unstable" in err and "gravity stiffness exceeds the springs" in err
