"""``platvib modal``: JSON keys, bad input (one line, exit 2), into the model."""

from __future__ import annotations

import json

import modal_truth as mt
import numpy as np
import pytest

from platvib.cli.main import main

TRUTH = mt.make_truth()


def _write(path, t, cols: dict) -> str:
    names = ["t", *cols]
    data = np.column_stack([t, *cols.values()])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    return str(path)


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    t, f, y = mt.simulate(TRUTH, duration=200, seed=4)
    cols = {"f1": f[0], **{f"a{i + 1}": y[i] for i in range(5)}}
    return _write(tmp_path_factory.mktemp("rec") / "rec.csv", t, cols), t, cols


@pytest.mark.slow
def test_json_keys_and_modes(record, capsys):
    path, _, _ = record
    argv = ["modal", path, "--inputs", "f1", "--outputs", "a1,a2,a3,a4,a5", "--band", "5,70"]
    assert main([*argv, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == "plscf" and doc["band_hz"] == [5.0, 70.0]
    assert isinstance(doc["warnings"], list)
    f = [m["frequency_hz"] for m in doc["modes"]]
    assert f == sorted(f) and len(f) == 5
    np.testing.assert_allclose(f, TRUTH.frequency_hz, rtol=1e-3)
    m = doc["modes"][0]
    assert set(m) == {
        "frequency_hz",
        "damped_frequency_hz",
        "damping_ratio",
        "frequency_std_hz",
        "damping_ratio_std",
        "shape",
        "mpc",
    }
    assert set(m["shape"]) == {"a1", "a2", "a3", "a4", "a5"}
    assert m["damped_frequency_hz"] == pytest.approx(
        m["frequency_hz"] * np.sqrt(1 - m["damping_ratio"] ** 2)
    )


@pytest.mark.slow
def test_plot_and_html(record, tmp_path, capsys):
    path, _, _ = record
    png, html = tmp_path / "stab.png", tmp_path / "modal.html"
    argv = ["modal", path, "--inputs", "f1", "--outputs", "a1,a2,a3,a4,a5", "--band", "5,70"]
    assert main([*argv, "--plot", str(png), "--html", str(html)]) == 0
    out = capsys.readouterr().out
    assert png.stat().st_size > 10_000
    text = html.read_text()
    assert "stabilisation diagram" in text and "modes.5.frequency_hz" in text
    assert "no physical mode" not in out


def _bad(tmp_path, capsys, t, cols, argv_extra=(), outputs="a1,a2"):
    path = _write(tmp_path / "bad.csv", t, cols)
    code = main(["modal", path, "--outputs", outputs, "--band", "5,40", *argv_extra])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    return err


def _noise(n=20000, seed=0):
    rng = np.random.default_rng(seed)
    return np.arange(n) / 200.0, rng.standard_normal((3, n))


@pytest.mark.slow
def test_bad_records(tmp_path, capsys):
    t, x = _noise()
    err = _bad(tmp_path, capsys, t[:500], {"a1": x[0, :500], "a2": x[1, :500]})
    assert "too short" in err
    err = _bad(tmp_path, capsys, t, {"a1": x[0], "a2": np.ones_like(t)})
    assert "constant" in err and "a2" in err
    clip = np.clip(x[0], -1.5, 1.5)
    err = _bad(tmp_path, capsys, t, {"a1": clip, "a2": x[1]})
    assert "clipped" in err and "a1" in err
    t2 = t.copy()
    t2[100] = t2[99]
    err = _bad(tmp_path, capsys, t2, {"a1": x[0], "a2": x[1]})
    assert "time does not increase" in err
    err = _bad(tmp_path, capsys, t, {"a1": x[0], "a2": x[1]}, outputs="a1,a1")
    assert "named twice" in err
    from scipy import signal

    slow = signal.sosfilt(signal.butter(8, 1.0, fs=200, output="sos"), x[2])
    err = _bad(tmp_path, capsys, t, {"f": slow, "a1": x[0], "a2": x[1]}, ("--inputs", "f"))
    assert "does not excite" in err
    path = tmp_path / "nan.csv"
    path.write_text("t,a1,a2\n0,1,2\n0.005,nan,1\n")
    assert main(["modal", str(path), "--outputs", "a1,a2"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.slow
def test_poor_coherence_warns(tmp_path, capsys):
    t, f, y = mt.simulate(TRUTH, duration=120, seed=6)
    rng = np.random.default_rng(0)
    cols = {"f1": f[0], "a1": y[0] + 3 * y[0].std() * rng.standard_normal(t.size), "a2": y[1]}
    path = _write(tmp_path / "coh.csv", t, cols)
    assert (
        main(["modal", path, "--inputs", "f1", "--outputs", "a1,a2", "--band", "5,70", "--json"])
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert any("coherence" in w for w in doc["warnings"])


@pytest.mark.slow
def test_into_the_model_and_identify_rows(tmp_path, capsys):
    from platvib.analysis.linear import linearize
    from platvib.apps.identify.data import read_modal_csv
    from platvib.model.spec import load_model

    spec = load_model("paper")
    q = spec.configuration(None, None)
    lin = linearize(spec, q)
    truth = mt.Truth(lin.M, lin.C, lin.K, None, None, None)  # the model's own M, C, K
    t, f, y = mt.simulate(truth, duration=200, inputs=(2,), outputs=(0, 1, 2, 3, 4), seed=3)
    cols = {"tau": f[0], **{f"a{i + 1}": y[i] for i in range(5)}}
    path = _write(tmp_path / "paper.csv", t, cols)
    ident = tmp_path / "ident.csv"
    argv = [
        "modal",
        path,
        "--inputs",
        "tau",
        "--outputs",
        "a1,a2,a3,a4,a5",
        "--band",
        "2,60",
        "--model",
        "paper",
        "--sensors",
        "a1=z_s,a2=theta1,a3=theta2,a4=theta3,a5=theta4",
        "--to-identify",
        str(ident),
        "--json",
    ]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    # the 9.4, 11.5 and 28.7 Hz modes of the model (the 3.8 Hz one, 20 % damped, is not reported)
    assert [m["model_mode"] for m in doc["modes"]] == [2, 3, 4]
    assert all(m["mac"] > 0.9 for m in doc["modes"])
    before = ident.read_text()
    assert main(argv) == 2  # the same modes at the same pose again: refused, file kept
    assert "already holds mode 2" in capsys.readouterr().err
    assert ident.read_text() == before
    data = read_modal_csv(ident, spec.joint_names, lin.free_names)
    assert data.n == 3
    np.testing.assert_array_equal(data.mode, [2, 3, 4])
    from platvib.analysis.modes import modes

    # the loop closes: identify, given these rows, recovers the stiffness the record was made
    # with (the model file's own, 1e4 N m/rad) within 3 sigma
    assert main(["identify", "paper", str(ident), "--joints", "theta2", "--json"]) == 0
    fitted = json.loads(capsys.readouterr().out)
    k, sk = fitted["parameters"]["theta2.stiffness"], fitted["std"]["theta2.stiffness"]
    assert abs(k - 1e4) < 3 * sk and sk < 0.02 * k
    f_model = modes(lin).omega / (2 * np.pi)
    # |lambda| of the non-proportionally damped model is near its undamped frequency
    np.testing.assert_allclose(data.frequency_hz[:3], f_model[1:4], rtol=0.02)


@pytest.mark.slow
def test_hammer_record_is_recognised(tmp_path, capsys):
    t, f, y = mt.simulate_hammer(TRUTH, double_hit=2, overload=5, seed=1, n_hits=10)
    path = _write(tmp_path / "ham.csv", t, {"F": f[0], **{f"a{i + 1}": y[i] for i in range(5)}})
    argv = ["modal", path, "--inputs", "F", "--outputs", "a1,a2,a3,a4,a5", "--band", "5,70"]
    assert main([*argv, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == "hammer"
    assert any("double hit" in w for w in doc["warnings"])
    assert any("overload" in w for w in doc["warnings"])
    np.testing.assert_allclose(
        [m["frequency_hz"] for m in doc["modes"]], TRUTH.frequency_hz, rtol=1e-3
    )


@pytest.mark.parametrize("estimator", ["h2", "hv"])
@pytest.mark.slow
def test_estimator_choice(record, capsys, estimator):
    path, _, _ = record
    argv = ["modal", path, "--inputs", "f1", "--outputs", "a1,a2,a3,a4,a5", "--band", "5,70"]
    assert main([*argv, "--estimator", estimator, "--json"]) == 0
    f = [m["frequency_hz"] for m in json.loads(capsys.readouterr().out)["modes"]]
    np.testing.assert_allclose(f, TRUTH.frequency_hz, rtol=1e-3)
    argv = ["modal", path, "--outputs", "a1,a2", "--band", "5,70", "--estimator", estimator]
    assert main(argv) == 2  # no inputs: no FRF to choose
    err = capsys.readouterr().err
    assert "--estimator" in err and err.count("\n") == 1


def test_a_channel_past_1e100_is_refused(tmp_path, capsys):
    """Found by the fuzzer: a response scaled by 1e300 (finite) made numpy's SVD fail to
    converge in SSI-cov (its correlations overflow): one line naming the channel."""
    t, x = _noise()
    err = _bad(tmp_path, capsys, t, {"a1": x[0], "a2": 1e300 * x[1]})
    assert "a2" in err and "1e+100" in err


def test_a_band_past_the_records_nyquist_is_one_line(tmp_path, capsys):
    """Found by the fuzzer: time scaled by 1e12 (a sample rate of 2e-10 Hz) made scipy's
    Welch raise "nperseg=0" before the band was checked against the record."""
    t, x = _noise()
    err = _bad(tmp_path, capsys, t * 1e12, {"f": x[2], "a1": x[0], "a2": x[1]}, ("--inputs", "f"))
    assert "Nyquist" in err and "bad.csv" in err


@pytest.mark.slow
def test_output_only_is_refined_unless_asked_not_to(record, capsys):
    """Output only, ``ssi-cov`` reports its Whittle-refined modes by default and SSI's own
    with ``--no-refine`` (the library's ``refine`` flag, the same numbers); ``--no-refine``
    with ``--inputs`` is one line, exit 2."""
    from platvib.apps.modal import analyse
    from platvib.apps.modal.records import read_record

    path, _, _ = record
    argv = ["modal", path, "--outputs", "a1,a2,a3,a4,a5", "--band", "5,70", "--json"]
    rec = read_record(path, ["a1", "a2", "a3", "a4", "a5"], [], "t")  # as the command reads it
    figures = {}
    for extra, refine in (((), True), (("--no-refine",), False)):
        assert main([*argv, *extra]) == 0
        doc = json.loads(capsys.readouterr().out)
        assert doc["method"] == "ssi-cov"
        assert doc["refined_modes"] == (len(doc["modes"]) if refine else 0)
        figures[refine] = [m["frequency_hz"] for m in doc["modes"]]
        direct = analyse(None, rec.outputs, rec.fs, (5.0, 70.0), "ssi-cov", refine=refine)
        np.testing.assert_allclose(
            figures[refine], [m.frequency_hz for m in direct.modes], rtol=1e-9
        )
    assert len(figures[True]) == len(figures[False]) == 5
    assert figures[True] != figures[False]  # the refinement moved the estimates
    assert main(argv[:-1]) == 0  # the table says which estimates it prints
    assert "(5 of 5 modes refined by maximum likelihood)" in capsys.readouterr().out
    np.testing.assert_allclose(figures[True], TRUTH.frequency_hz, rtol=5e-3)
    code = main(["modal", path, "--inputs", "f1", "--outputs", "a1,a2", "--no-refine"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--no-refine" in err, err
