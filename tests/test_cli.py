"""The command line: JSON documents, files written, and user errors as one line + exit 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from platvib.cli import main


def run_cli(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_modes_json_has_the_design_keys(capsys):
    status, out, err = run_cli(capsys, "modes", "--json")
    assert status == 0
    doc = json.loads(out)
    for key in (
        "model",
        "variant",
        "gravity",
        "q",
        "input_dof",
        "dof_names",
        "natural_frequencies_hz",
        "damped_frequencies_hz",
        "damping_ratios",
        "mode_shapes",
        "effective_mass_fraction",
        "static_sag_m",
    ):
        assert key in doc
    assert doc["model"] == "paper" and doc["variant"] == "isolated" and doc["gravity"] is True
    assert doc["input_dof"] == "z_u"
    assert doc["dof_names"] == ["z_s", "theta1", "theta2", "theta3", "theta4", "theta5", "theta6"]
    f = doc["natural_frequencies_hz"]
    assert len(f) == 7 and f == sorted(f)
    assert len(doc["static_sag_m"]) == 3
    assert np.array(doc["mode_shapes"]).shape == (7, 7)


def test_modes_flags(capsys):
    _, out, _ = run_cli(
        capsys, "modes", "--rigid", "--no-gravity", "--json", "--q=-1.2,0.5,0.3,0.2,0.1,0.4"
    )
    doc = json.loads(out)
    assert doc["variant"] == "rigid" and doc["gravity"] is False and doc["input_dof"] == "z_s"
    assert doc["q"]["theta1"] == -1.2 and len(doc["natural_frequencies_hz"]) == 6
    assert doc["static_sag_m"] == [0.0, 0.0, 0.0]
    status, out, _ = run_cli(capsys, "modes", "--config", "folded")
    assert status == 0 and "mode" in out and "static tool sag" in out


@pytest.mark.slow
def test_frf_json_csv_and_plot(capsys, tmp_path):
    csv = tmp_path / "h.csv"
    png = tmp_path / "h.png"
    status, out, err = run_cli(
        capsys,
        "frf",
        "--output",
        "theta6",
        "--points",
        "50",
        "--log",
        "--csv",
        str(csv),
        "--plot",
        str(png),
        "--json",
    )
    assert status == 0
    doc = json.loads(out)
    assert set(doc) >= {
        "input",
        "output",
        "units",
        "frequency_hz",
        "magnitude",
        "phase_deg",
        "real",
        "imag",
    }
    assert doc["input"] == "z_u" and doc["output"] == "theta6" and doc["units"] == "rad/m"
    assert len(doc["frequency_hz"]) == 50
    assert np.allclose(np.hypot(doc["real"], doc["imag"]), doc["magnitude"])
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert table.shape == (50, 6)
    assert png.stat().st_size > 10_000
    assert "wrote" in err  # human text goes to stderr under --json


@pytest.mark.slow
def test_analyze_writes_the_main_job(capsys, tmp_path):
    out_dir = tmp_path / "out"
    status, out, _ = run_cli(capsys, "analyze", "--out", str(out_dir))
    assert status == 0
    assert "rigid" in out and "isolated" in out
    for name in (
        "bode_theta6.png",
        "bode_ee_z.png",
        "summary.json",
        "frf_rigid_ee_z.csv",
        "frf_isolated_theta6.csv",
    ):
        assert (out_dir / name).is_file(), name
    summary = json.loads((out_dir / "summary.json").read_text())
    assert set(summary["variants"]) == {"rigid", "isolated"}


def test_urdf_command(capsys, tmp_path):
    path = tmp_path / "m.urdf"
    status, _, _ = run_cli(capsys, "urdf", "--rigid", "-o", str(path))
    assert status == 0 and "<robot" in path.read_text() and 'name="z_u"' not in path.read_text()
    status, out, _ = run_cli(capsys, "urdf")
    assert status == 0 and 'joint name="z_u"' in out


BAD_ARGS = [
    (["modes", "no_such_model"], "no_such_model"),
    (["modes", "--config", "nope"], "unknown configuration"),
    (["modes", "--q=1,2"], "needs 6 values"),
    (["modes", "--q=1,x,3"], "comma-separated numbers"),
    (["modes", "--q=1,2,3,4,5,nan"], "finite"),
    (["frf", "--output", "theta9"], "unknown output"),
    (["frf", "--fmin", "10", "--fmax", "1"], "fmin"),
    (["frf", "--points", "1"], "points"),
    (["modes", "--config", "home", "--q=0,0,0,0,0,0"], "not both"),
    (["nonsense"], "invalid choice"),
    (["frf", "--fmax", "1e300", "--log"], "beyond"),
    (["frf", "--csv", "/proc/no/such/dir/h.csv"], "No such file"),
    (["frf", "--plot", "h.txt"], "must end in .png, .svg or .pdf"),
    (["analyze", "--out", "/proc/no/such/dir"], "No such file"),
    (["modes", "/"], "is a directory"),
    (["frf", "--iso-class", "C", "--speed", "1e300"], "--speed"),
    (["modes", "--bogus"], "unrecognized"),
]


@pytest.mark.parametrize("argv,words", BAD_ARGS, ids=[" ".join(a) for a, _ in BAD_ARGS])
@pytest.mark.slow
def test_user_errors_are_one_line_and_exit_2(capsys, argv, words):
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse errors
        status = exc.code
    out, err = capsys.readouterr()
    assert status == 2
    assert out == ""
    assert err.count("\n") == 1 and words in err
    assert "Traceback" not in err


def test_bad_model_file_from_a_real_process(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[platform]\nmass = -1\n")
    proc = subprocess.run(
        [sys.executable, "-m", "platvib", "modes", str(bad), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1
    assert str(bad) in proc.stderr and "platform.mass" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_statically_unstable_configuration_has_no_frequency_response(capsys, tmp_path):
    """A joint spring far below its gravity stiffness: modes and frf refuse it (exit 2)."""
    text = open(
        __import__("platvib.model.spec", fromlist=["BUILTIN_DIR"]).BUILTIN_DIR / "paper.toml"
    ).read()
    text = text.replace("stiffness = 10000.0", "stiffness = 1.0", 2)
    path = tmp_path / "weak.toml"
    path.write_text(text)
    for command in (["modes"], ["frf", "--output", "ee_z"]):
        status, out, err = run_cli(capsys, *command, str(path), "--json")
        assert status == 2 and out == "" and "statically unstable" in err, command
    status, out, _ = run_cli(capsys, "frf", str(path), "--no-gravity", "--json")
    assert status == 0 and json.loads(out)["output"] == "ee_z"


@pytest.mark.slow
def test_modes_plot_and_gif(capsys, tmp_path):
    png, gif = tmp_path / "m.png", tmp_path / "m.gif"
    status, out, err = run_cli(
        capsys, "modes", "--rigid", "--plot", str(png), "--gif", str(gif), "--mode", "2", "--json"
    )
    assert status == 0 and json.loads(out)["variant"] == "rigid"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and gif.read_bytes()[:6] == b"GIF89a"
    status, _, err = run_cli(capsys, "modes", "--gif", str(gif), "--mode", "99")
    assert status == 2 and "--mode" in err


@pytest.mark.slow
def test_every_value_flag_given_as_double_dash_is_one_line_exit_2(capsys):
    """``FLAG=--`` (argparse drops the "--") handed the flag an empty list: TypeError."""
    import argparse

    from platvib.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    tried = 0
    for name, command in sub.choices.items():
        for action in command._actions:
            if not action.option_strings or action.nargs not in (None, "?"):
                continue
            if isinstance(action, (argparse._StoreTrueAction, argparse._HelpAction)):
                continue
            flag = action.option_strings[-1]
            with pytest.raises(SystemExit) as exc:
                main([name, f"{flag}=--"])
            err = capsys.readouterr().err
            assert exc.value.code == 2 and err.count("\n") == 1, (name, flag, err)
            assert "expected a value" in err, (name, flag, err)
            tried += 1
    assert tried > 50


def _paper_edited(tmp_path, old: str, new: str):
    from platvib.model.spec import resolve_model_path

    text = resolve_model_path("paper").read_text()
    assert old in text
    path = tmp_path / "edited.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("a = -0.425\n", "a = -425\n", "links[1].a"),
        ("d = 0.08916\n", "d = 89.16\n", "links[0].d"),
    ],
)
def test_lengths_in_mm_are_said_to_be_mm_not_unstable(tmp_path, capsys, old, new, field):
    path = _paper_edited(tmp_path, old, new)
    status, _, err = run_cli(capsys, "modes", str(path))
    assert status == 2 and err.count("\n") == 1, err
    assert field in err and "lengths in mm?" in err and "unstable" not in err, err


def test_a_sag_limit_in_mm_is_asked_about(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["isolate", "--max-sag", "20"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "a sag limit of 20 m?" in err and err.count("\n") == 1, err


def test_an_implausibly_small_mass_is_refused_not_answered_with_nan(tmp_path, capsys):
    path = _paper_edited(tmp_path, "mass = 3.7\n", "mass = 1e-165\n")
    status, out, err = run_cli(capsys, "modes", "--json", str(path))
    assert status == 2 and out == "" and "mass" in err and "1e-165" in err, err


def test_frf_points_cap_is_stated_in_memory_terms(capsys):
    status, out, err = run_cli(capsys, "frf", "--points", "2000000")
    assert status == 2 and err.count("\n") == 1 and "--points" in err and "GB" in err, err


def test_sweep_chunk_cap_is_stated_in_memory_terms(tmp_path, capsys):
    argv = ["sweep", "paper", "--grid", "theta2=-1:1:3", "--chunk", "1000000"]
    status, _, err = run_cli(capsys, *argv, "--out", str(tmp_path / "s"))
    assert status == 2 and err.count("\n") == 1 and "--chunk" in err and "GB" in err, err


def test_frf_refuses_a_nan_frequency_and_solves_in_blocks(monkeypatch):
    import numpy as np

    from platvib.analysis import frf as frf_module
    from platvib.analysis.linear import linearize
    from platvib.errors import ArgumentError
    from platvib.model.spec import load_model

    spec = load_model("paper")
    lin = linearize(spec, spec.configuration())
    with pytest.raises(ArgumentError, match="finite"):
        frf_module.frf(lin, ["ee_z"], [float("nan")])
    freq = np.linspace(1.0, 100.0, 37)
    whole = frf_module.frf(lin, ["ee_z", "z_s"], freq).response
    monkeypatch.setattr(frf_module, "SOLVE_BLOCK_BYTES", 1)  # one frequency a block
    blocks = frf_module.frf(lin, ["ee_z", "z_s"], freq).response
    np.testing.assert_allclose(blocks, whole, rtol=1e-13, atol=0)
    # closed form at one frequency: (K - w^2 M + j w C) x = b
    w = 2 * np.pi * freq[5]
    rhs = lin.b_k - w**2 * lin.b_m + 1j * w * lin.b_c
    x = np.linalg.solve(lin.K - w**2 * lin.M + 1j * w * lin.C, rhs)
    np.testing.assert_allclose(frf_module.response_matrix(lin, [w])[:, 0], x, rtol=1e-12)


@pytest.mark.slow
def test_verify_reports_the_true_analytic_peak_not_a_grid_sample():
    """verify's "peak [Hz] an/sim" was the grid's largest sample (11.24 Hz for a 10.056 Hz
    resonance): the analytic side is now the true maximum, against a dense scan."""
    import numpy as np

    from platvib.analysis.frf import frf, response_matrix
    from platvib.analysis.linear import linearize
    from platvib.apps.simulate.sinestream import SinestreamResult
    from platvib.model.spec import load_model

    spec = load_model("paper")
    lin = linearize(spec, spec.configuration())
    grid = np.linspace(1.0, 100.0, 12)  # 9 Hz apart: far coarser than the resonance
    analytic = frf(lin, ["ee_z"], grid)
    n = grid.size
    sim = SinestreamResult(
        frequency_hz=grid, response=analytic.response.copy(), harmonics=np.zeros((1, n, 1)),
        outputs=("ee_z",), input_name=lin.input_name, units=analytic.units, amplitude_m=1e-3,
        settling_periods=np.ones(n), step_s=np.ones(n), linear=True, seconds=0.0,
    )  # fmt: skip
    per = sim.compare(analytic)["per_output"]["ee_z"]
    dense = np.linspace(1.0, 100.0, 400_001)  # 0.25 mHz apart
    rows, direct = lin.output_map(["ee_z"])
    mag = np.abs(rows @ response_matrix(lin, 2 * np.pi * dense) + direct[:, None])[0]
    true_hz = dense[np.argmax(mag)]
    assert abs(per["peak_hz_analytic"] - true_hz) < 5e-4
    assert min(abs(per["peak_hz_analytic"] - grid)) > 0.1  # not a grid point
    assert per["peak_hz_simulated_grid"] in grid


def test_a_decoupled_output_is_said_zero_not_rising(capsys):
    """The model file says theta6 is decoupled from vertical motion at wrist_turned: |H| of
    3.7e-20 was "rising at 100 Hz"."""
    status, out, _ = run_cli(capsys, "frf", "--config", "wrist_turned", "--output", "theta6")
    assert status == 0
    head = out.splitlines()[0]
    assert "zero to round-off" in head and "rising" not in head, head
    status, out, _ = run_cli(capsys, "frf", "--output", "theta6")  # coupled: still rising
    assert "rising at 100 Hz" in out.splitlines()[0]


def _subparsers():
    import argparse

    from platvib.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


def test_one_vocabulary_every_command_takes_json_and_out_is_the_file_or_directory():
    for name, command in _subparsers().items():
        flags = command._option_string_actions
        assert "--json" in flags, name
        shown = {s for a in command._actions if a.help != "==SUPPRESS==" for s in a.option_strings}
        # what the command writes is -o/--out (a file) or --out (a directory) everywhere
        for old in ("--output-file", "--force"):
            if old in flags and name != "estimate":  # estimate's --force is its force column
                assert old not in shown, (name, old)
        if "-o" in flags:
            assert flags["-o"] is flags["--out"], name


@pytest.mark.parametrize(
    ("argv", "old", "new"),
    [
        (["urdf", "--output", "{tmp}/a.urdf"], "--output", "--out"),
        (["statespace", "--output-file", "{tmp}/a.json"], "--output-file", "--out"),
    ],
)
def test_old_spellings_still_work_and_name_the_new_one(tmp_path, capsys, argv, old, new):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    status, _, err = run_cli(capsys, *argv)
    assert status == 0, err
    assert f"{old} is deprecated: use {new}" in err and err.count("deprecated") == 1, err
    assert len(list(tmp_path.iterdir())) == 1
    status, _, err = run_cli(capsys, *[new if a == old else a for a in argv])
    assert status == 0 and "deprecated" not in err, err


def test_deprecated_sweep_force_and_estimate_model_say_the_new_spelling(tmp_path, capsys):
    argv = ["sweep", "paper", "--grid", "theta2=-1:1:3", "--fields", "f", "--quiet"]
    status, _, err = run_cli(capsys, *argv, "--force", "--out", str(tmp_path / "s"))
    assert status == 0 and "--force is deprecated: use --allow-large" in err, err
    text = _subparsers()["sweep"].format_help()
    assert "read_parquet(DIR)" not in text and "read_sweep" in text
    with pytest.raises(SystemExit):
        main(["estimate", "--model", "paper", "--help"])
    assert "--model is deprecated: use MODEL" in capsys.readouterr().err


def test_urdf_takes_json(tmp_path, capsys):
    status, out, _ = run_cli(capsys, "urdf", "--json")
    doc = json.loads(out)
    assert status == 0 and doc["urdf"].startswith("<?xml") and doc["model"] == "paper"
    status, out, _ = run_cli(capsys, "urdf", "--json", "-o", str(tmp_path / "m.urdf"))
    assert json.loads(out)["file"] == str(tmp_path / "m.urdf")
    assert (tmp_path / "m.urdf").read_text() == doc["urdf"]


def test_analyze_arms_writes_into_out(tmp_path, capsys):
    import csv

    out = tmp_path / "arms"
    status, _, err = run_cli(capsys, "analyze", "--arm", "ur5", "--out", str(out))
    assert status == 0, err
    rows = list(csv.DictReader((out / "arms.csv").open()))
    doc = json.loads((out / "arms.json").read_text())
    assert [r["arm"] for r in rows] == [a["arm"] for a in doc["arms"]] == ["ur5"]
    assert float(rows[0]["isolated_f1_hz"]) == pytest.approx(doc["arms"][0]["isolated"]["f1_hz"])


@pytest.mark.slow
def test_control_simulate_without_move_to_does_not_say_the_arm_moves(capsys):
    import re

    argv = ["control", "--samples", "1", "--simulate", "0.3", "--schedule", "observer"]
    status, out, err = run_cli(capsys, *argv)
    assert status == 0, err
    assert "the arm moves" not in out and "holds its pose (no --move-to)" in out, out
    line = next(ln for ln in out.splitlines() if "observer on" in ln)
    assert not re.search(r"\d\.\d{6,}", line) and "final estimate" in line, line


def test_a_report_made_by_main_called_from_python_shows_that_command(tmp_path):
    """The provenance of ``main([...])``'s report is the command it ran, not the calling
    interpreter's argv (a notebook, a test runner, a worker process)."""
    from platvib.cli.main import main
    from platvib.report.command import COMMAND_ARGV

    page = tmp_path / "modes.html"
    assert main(["modes", "--modes", "1", "--html", str(page)]) == 0
    html = page.read_text(encoding="utf-8")
    assert "platvib modes --modes 1 --html" in html
    assert COMMAND_ARGV.get() is None  # reset after the command
