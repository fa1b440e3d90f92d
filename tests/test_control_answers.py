"""What ``platvib control`` tells a user (issue 24.8, and the control parts of 24.14-15): the
passive baseline is the best passive isolator, ratios are worded true both ways, actuator
limits are checked, the headline is the sampled loop's, and hostile values are one line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from platvib.cli import main
from platvib.model.spec import resolve_model_path


def _model(tmp_path, name, table):
    text = (
        resolve_model_path("paper")
        .read_text()
        .replace("damping_ratio = 0.2\n", "damping_ratio = 0.2\n\n[isolator.actuator]\n" + table, 1)
    )
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return str(path)


def _run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_passive_controller_is_the_best_passive_isolator(capsys):
    """--controller passive reports the optimiser's isolator (damping ratio 0.65), not the
    model's (0.2), whose tool RMS is higher; the ratio line says 'equal'."""
    from platvib.analysis.excitation import iso8608
    from platvib.analysis.linear import linearize
    from platvib.apps.control import ActivePlant, passive_controller
    from platvib.apps.control.evaluate import figures
    from platvib.model.spec import load_model

    status, out, _ = _run(capsys, "control", "--controller", "passive", "--json")
    assert status == 0
    doc = json.loads(out)
    for key in ("tool_rms_m", "tool_acc_rms_m_s2", "stroke_rms_m"):
        assert doc["worst"][key] == pytest.approx(doc["passive_worst"][key], rel=1e-9)
    spec = load_model("paper")
    core = ActivePlant.from_linear(linearize(spec, spec.configuration("default")))
    current = figures(core.shaped(iso8608("C", 1.0)), passive_controller(core.m))[1]
    assert doc["worst"]["tool_rms_m"] < 0.99 * current.tool_rms_m  # not the current isolator
    status, out, _ = _run(capsys, "control", "--controller", "passive")
    assert "equal (within 0.5 %) to the best passive" in out and "x lower" not in out


def test_ratio_words_are_true_both_ways():
    from platvib.cli.control import ratio_words

    assert ratio_words(2.53, 2.89).startswith(f"{2.89 / 2.53:.3g} x higher")
    assert ratio_words(2.89, 2.53).startswith(f"{2.89 / 2.53:.3g} x lower")
    assert ratio_words(1.0, 1.001).startswith("equal")


def test_actuator_limits_of_the_model_are_checked(tmp_path, capsys):
    """1 N and 10 um limits: 3 x the RMS force and stroke (about 160 N, 1 mm) break both."""
    path = _model(tmp_path, "weak", "force_limit = 1.0\nstroke_limit = 1e-5\n")
    status, out, err = _run(capsys, "control", path, "--json")
    assert status == 0
    doc = json.loads(out)
    lim = doc["actuator_limits"]
    head = doc["headline"]
    assert lim["force_3sigma_n"] == pytest.approx(3 * head["force_rms_n"])
    assert lim["force_3sigma_n"] > 1.0 and lim["stroke_3sigma_m"] > 1e-5
    assert not lim["force_ok"] and not lim["stroke_ok"]
    assert any("force limit 1 N" in w for w in doc["warnings"]), doc["warnings"]
    assert any("stroke limit 0.01 mm" in w for w in doc["warnings"]), doc["warnings"]
    status, out, err = _run(capsys, "control", path)
    assert "NOT FEASIBLE with this actuator" in out


def test_a_loop_sampled_below_the_modes_is_headlined_unstable(tmp_path, capsys):
    """At 2.5 Hz (the isolator mode is near 4 Hz) the sampled LQG is unstable: the headline
    says so and gives no 'x lower'. The reference: the linear loop run in the time domain at
    that rate on a slow sine floor grows without bound (or diverges)."""
    from platvib.analysis.linear import linearize
    from platvib.apps.control import ActivePlant, ControlSettings, design_controller
    from platvib.apps.control.timedomain import simulate_closed_loop
    from platvib.apps.simulate import Sine
    from platvib.errors import UnstableError
    from platvib.model.spec import load_model

    # the force limit out of the way: the reference run must not be held by saturation
    path = _model(tmp_path, "slow", "sample_rate = 2.5\nbandwidth = 1.0\nforce_limit = 1e12\n")
    status, out, _ = _run(capsys, "control", path, "--json")
    doc = json.loads(out)
    assert doc["closed_loop_stable"] is True and doc["sampled_loop_stable"] is False
    assert doc["headline"] is None and doc["headline_loop"] == "sampled"
    status, out, _ = _run(capsys, "control", path)
    first = out.splitlines()[0]
    assert "UNSTABLE at the 2.5 Hz sample rate" in first and "stable everywhere" not in first
    assert "x lower" not in out
    spec = load_model(path)
    core = ActivePlant.from_linear(linearize(spec, spec.configuration("default")))
    settings = ControlSettings()
    shaped = core.shaped(settings.psd, settings.band_hz)
    ctrl = design_controller(core, shaped, settings)
    try:
        sim = simulate_closed_loop(
            shaped, ctrl, 100.0, linear=True, ground=Sine(1e-3, 0.05), settle_s=0.0
        )
    except UnstableError:
        return
    tool = np.abs(sim.tool_m)
    assert not np.all(np.isfinite(tool)) or tool[-20:].max() > 1e6 * tool[:20].max()


def test_van_loan_is_the_lyapunov_closed_form_for_a_fast_mode_sampled_slowly():
    """A 1.6 kHz mode sampled at 20 Hz: Q = P - Phi P Phi' with P the continuous Lyapunov
    solution (the one-shot block exponential lost it to cancellation: all zeros)."""
    import scipy.linalg as sl

    from platvib.apps.control.runner import van_loan

    a = np.array([[0.0, 1.0], [-1e8, -2e3]])
    bqb = np.array([[0.0, 0.0], [0.0, 1.0]])
    p = sl.solve_continuous_lyapunov(a, -bqb)
    for h in (1e-6, 1e-3, 0.05):
        phi, q = van_loan(a, bqb, h)
        e = sl.expm(a * h)
        np.testing.assert_allclose(phi, e, atol=1e-12 * max(1.0, np.abs(e).max()))
        ref = p - e @ p @ e.T
        assert np.abs(q - ref).max() < 1e-9 * np.abs(ref).max(), h


def test_sensor_noise_densities_far_apart_are_designed_or_refused_in_one_line(tmp_path, capsys):
    """accelerometer 1e6, encoder 1e-15 (both accepted by the model check): the LQG is
    designed (whitened filter); the discrete design is refused in one line."""
    path = _model(tmp_path, "noise", "accelerometer_noise = 1e6\nencoder_noise = 1e-15\n")
    status, out, err = _run(capsys, "control", path, "--json")
    assert status == 0, err
    doc = json.loads(out)
    assert doc["closed_loop_stable"] is True and math.isfinite(doc["worst"]["tool_rms_m"])
    status, out, err = _run(capsys, "control", path, "--discrete")
    assert status in (0, 2) and "Traceback" not in err
    if status == 2:
        assert err.count("\n") == 1 and "[isolator.actuator]" in err


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--simulate=nan"], "finite"),
        (["--simulate=inf"], "finite"),
        (["--simulate", "1000", "--schedule", "observer"], "samples"),
        (["--simulate", "1000", "--move-to", "0.3,-1,0.2,-0.6,1.1,0.4"], "samples"),
    ],
)
@pytest.mark.slow
def test_simulation_lengths_are_bounded_on_every_path(capsys, argv, needle):
    status, out, err = _run(capsys, "control", *argv)
    assert status == 2
    assert err.count("\n") == 1 and needle in err, err


@pytest.mark.slow
def test_a_simulation_below_the_floor_band_is_refused_and_a_fast_one_runs(tmp_path, capsys):
    slow = _model(tmp_path, "slow", "sample_rate = 20.0\nbandwidth = 5.0\n")
    status, out, err = _run(capsys, "control", slow, "--simulate", "5")
    assert status == 2 and "400 Hz" in err and err.count("\n") == 1, err
    fast = _model(tmp_path, "fast", "sample_rate = 1e6\n")
    status, out, err = _run(capsys, "control", fast, "--simulate", "0.005", "--json")
    assert status == 0, err
    assert json.loads(out)["simulation"]["duration_s"] == pytest.approx(0.005)
