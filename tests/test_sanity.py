"""Sanity warnings: each fires on the mistake it is for and stays silent on the built-in models."""

from __future__ import annotations

import json

import pytest

from platvib.analysis.linear import linearize
from platvib.analysis.sanity import linear_warnings, model_warnings
from platvib.cli import main
from platvib.model.spec import BUILTIN_DIR, builtin_models, load_model

PAPER = (BUILTIN_DIR / "paper.toml").read_text()


def _model(tmp_path, old: str, new: str, count: int = 1):
    assert old in PAPER
    path = tmp_path / "m.toml"
    path.write_text(PAPER.replace(old, new, count))
    return path


def _run(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("name", builtin_models())
def test_silent_on_the_built_in_models(name):
    spec = load_model(name)
    q = spec.configuration()
    for rigid in (False, True):
        assert model_warnings(spec, q) + linear_warnings(linearize(spec, q, rigid=rigid)) == []
    for cname, values in spec.configurations.items():  # every named pose is inside the ranges
        assert model_warnings(spec, values) == [], cname


def test_silent_from_the_cli(capsys):
    status, out, err = _run(capsys, ["modes", "--json"])
    assert status == 0 and err == ""
    assert json.loads(out)["warnings"] == []


def _soft_joint(tmp_path, joint: str, stiffness: str = "8.0"):
    i = PAPER.index(f'name = "{joint}"')
    j = PAPER.index("stiffness = 10000.0", i)
    path = tmp_path / "m.toml"
    path.write_text(
        PAPER[:j] + f"stiffness = {stiffness}" + PAPER[j + len("stiffness = 10000.0") :]
    )
    return path


def test_base_stiffness_in_the_wrong_units(tmp_path, capsys):
    # theta1 at 8.0 instead of 8000 N m/rad: the first mode falls to 0.32 Hz
    status, out, err = _run(capsys, ["modes", str(_soft_joint(tmp_path, "theta1")), "--json"])
    assert status == 0
    said = json.loads(out)["warnings"]
    assert len(said) == 1 and "lowest natural frequency is 0.322 Hz" in said[0], said
    assert "units" in said[0]
    assert err.strip() == f"platvib modes: warning: {said[0]}"


def test_elbow_stiffness_in_the_wrong_units(tmp_path, capsys):
    # theta3 at 8.0 N m/rad: the tool sags a metre under gravity
    status, out, err = _run(capsys, ["modes", str(_soft_joint(tmp_path, "theta3")), "--json"])
    assert status == 0
    said = json.loads(out)["warnings"]
    assert any("tool sags 1.03e+03 mm" in w and "N m/rad" in w for w in said), said
    assert not any("ratio" in w for w in said), said  # 10000 / 8 = 1250: a plausible ratio


def test_isolator_stiffness_in_the_wrong_units(tmp_path, capsys):
    path = _model(tmp_path, "stiffness = 1.5e5", "stiffness = 100.0")
    status, out, err = _run(capsys, ["modes", str(path), "--json"])
    assert status == 0
    said = json.loads(out)["warnings"]
    assert any("isolator sags" in w and "N/m" in w for w in said), said


def test_stiffness_ratio(tmp_path):
    spec = load_model(_model(tmp_path, "stiffness = 7500.0", "stiffness = 7.5e-3"))
    said = model_warnings(spec, spec.configuration())
    assert any("ratio of 1.33e+06" in w for w in said), said
    spec = load_model(_model(tmp_path, "stiffness = 7500.0", "stiffness = 7.5e-2"))
    assert not any("ratio" in w for w in model_warnings(spec, spec.configuration()))


def test_q_outside_the_range(capsys):
    spec = load_model("kinova")
    lo, hi = spec.joints[1].range
    q = list(spec.configuration())
    q[1] = lo - 0.01
    said = model_warnings(spec, q)
    assert len(said) == 1 and spec.joints[1].name in said[0] and "outside its range" in said[0]
    status, out, err = _run(
        capsys, ["modes", "kinova", "--json", "--q=" + ",".join(str(v) for v in q)]
    )
    assert status == 0 and "outside its range" in err
    assert json.loads(out)["warnings"] == said


def test_negative_q_hint(capsys):
    with pytest.raises(SystemExit) as info:
        main(["modes", "--q", "-0.1,1,1,1,1,1"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "write --q=-0.1" in err and len(err.splitlines()) == 1


@pytest.mark.slow
def test_estimate_joint_takes_the_model_positionally(capsys, tmp_path):
    """``platvib estimate MODEL --joint J`` works as every other command's MODEL does."""
    status, out, err = _run(capsys, ["estimate", "paper", "--joint", "theta2", "--json"])
    assert status == 0, err
    positional = json.loads(out)
    status, out, err = _run(capsys, ["estimate", "--model", "paper", "--joint", "theta2", "--json"])
    assert status == 0, err
    assert json.loads(out)["stiffness"] == positional["stiffness"]
    status, out, err = _run(capsys, ["estimate", "x.csv", "--joint", "theta2"])
    assert status == 2 and "one of them" in err and len(err.strip().splitlines()) == 1


def test_low_mode_warning_states_the_modes_own_frequency(tmp_path, capsys):
    """At theta1 = 1e-9 N m/rad the spectrum spans about 1e17: the warning quotes the
    frequency `modes` reports (3.59e-6 Hz, its conditioned solver); a plain eigvals of
    M^-1 K gives 1.67e-6 Hz there, and without gravity at 1e-12 a negative root."""
    from platvib.analysis.modes import modes

    path = _soft_joint(tmp_path, "theta1", "1e-9")
    spec = load_model(path)
    lin = linearize(spec, spec.configuration())
    f1 = modes(lin).natural_frequencies_hz[0]
    said = [w for w in linear_warnings(lin) if "lowest natural frequency" in w]
    assert len(said) == 1 and f"is {f1:.3g} Hz" in said[0], (said, f1)
    assert f"natural_hz=[{f1:.4g}" in repr(lin)
