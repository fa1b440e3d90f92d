"""Model updating (platvib identify): sensitivities, recovery of a known truth, honesty.

The measured modes of these tests come from tests/identify_truth.py: the seed paper's mass
matrix formula, a finite-difference gravity stiffness of an independent potential energy and
scipy's eigh; none of platvib's model path makes them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from identify_truth import truth_modes

from platvib.apps.identify import (
    ModalData,
    PoseModels,
    design,
    fit,
    select_parameters,
    write_modal_csv,
)
from platvib.cli.main import main
from platvib.model.spec import load_model


def _truth(spec, rng, spread=0.3):
    """Stiffnesses off the model's by up to +-spread (joints and isolator)."""
    t = {lk.name: lk.stiffness * rng.uniform(1 - spread, 1 + spread) for lk in spec.links}
    if spec.isolator is not None:
        t["isolator"] = spec.isolator.stiffness * rng.uniform(1 - spread, 1 + spread)
    return t


def _measure(spec, truth, poses, n_modes, rel_noise, rng, shapes=()):
    """ModalData of the independent truth at the poses, with relative Gaussian noise."""
    q, mode, f, sh = [], [], [], []
    for pose in poses:
        freq, phi, names = truth_modes(spec, pose, truth)
        rows = [names.index(d) for d in shapes]
        for r in range(n_modes):
            q.append(pose)
            mode.append(r + 1)
            f.append(freq[r])
            sh.append(phi[rows, r])
    f = np.array(f)
    noisy = f * (1 + rel_noise * rng.standard_normal(len(f)))
    extra = {"shape_dofs": tuple(shapes), "shapes": np.array(sh)} if shapes else {}
    return ModalData.from_rows(spec.joint_names, np.array(q), mode, noisy, std_hz=1e-3 * f, **extra)


def _true_values(params, truth):
    return np.array([truth[p.owner] for p in params])


@pytest.fixture(scope="module")
def paper():
    return load_model("paper")


def test_truth_generator_agrees_with_the_model_at_the_file_values(paper):
    """The independent truth and platvib's model agree where they should (same stiffness)."""
    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes

    q = [0.3, -1.0, 1.2, -0.6, 1.1, 0.4]
    f_ref = truth_modes(paper, q, {})[0]
    f = modes(linearize(paper, q)).natural_frequencies_hz
    np.testing.assert_allclose(f, f_ref, rtol=1e-8)


def test_sensitivities_equal_central_differences(paper):
    rng = np.random.default_rng(5)
    params = select_parameters(paper, ("stiffness", "damping"))
    pm = PoseModels(paper, params, rng.uniform(-2.5, 2.5, size=(3, 6)))
    x = np.log(pm.p0 * rng.uniform(0.7, 1.3, size=len(params)))
    f, phi, dfdp = pm.undamped(np.exp(x))
    zeta, dz = pm.damping_ratios(np.exp(x), phi)
    h = 1e-5
    worst_f = worst_z = 0.0
    for i in range(len(params)):
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        fp, phip, _ = pm.undamped(np.exp(xp))
        fm, phim, _ = pm.undamped(np.exp(xm))
        zp = pm.damping_ratios(np.exp(xp), phip)[0]
        zm = pm.damping_ratios(np.exp(xm), phim)[0]
        worst_f = max(worst_f, np.abs((fp - fm) / (2 * h) - dfdp[:, :, i]).max() / f.max())
        worst_z = max(worst_z, np.abs((zp - zm) / (2 * h) - dz[:, :, i]).max())
    # relative to the largest frequency; damping ratios are O(0.1)
    assert worst_f < 1e-6, worst_f
    assert worst_z < 1e-6, worst_z
    assert np.abs(dfdp).max() > 0.1 and np.abs(dz).max() > 1e-3  # not trivially zero


def test_exact_data_recovers_the_truth(paper):
    rng = np.random.default_rng(11)
    truth = _truth(paper, rng)
    data = _measure(paper, truth, rng.uniform(-2.5, 2.5, size=(8, 6)), 4, 0.0, rng)
    res = fit(paper, data)
    ok = res.identifiable
    assert ok.sum() >= 4
    err = res.values / _true_values(res.params, truth) - 1
    assert np.abs(err[ok]).max() < 1e-6, err
    assert res.chi2 < 1e-6


def test_all_six_joints_from_six_modes_exactly(paper):
    """A rigid platform and every mode: every joint is identifiable and recovered exactly."""
    spec = paper.rigid()
    rng = np.random.default_rng(12)
    truth = _truth(spec, rng)
    data = _measure(spec, truth, rng.uniform(-2.5, 2.5, size=(8, 6)), 6, 0.0, rng)
    res = fit(spec, data)
    assert res.identifiable.all()
    err = res.values / _true_values(res.params, truth) - 1
    assert np.abs(err).max() < 1e-6, err


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_noisy_data_within_three_percent_and_three_sigma(paper, seed, tmp_path, capsys):
    """0.1 % noise, 8 poses x 4 modes, truth up to 30 % off: through the CLI and its JSON."""
    rng = np.random.default_rng(seed)
    truth = _truth(paper, rng)
    data = _measure(paper, truth, rng.uniform(-2.5, 2.5, size=(8, 6)), 4, 1e-3, rng)
    path = tmp_path / "modes.csv"
    write_modal_csv(data, path)
    assert main(["identify", "paper", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["parameters"]) == set(truth_key for truth_key in _names(truth))
    n_ok = 0
    for name, ok in doc["identifiable"].items():
        if not ok:
            assert doc["std"][name] is None
            continue
        n_ok += 1
        value, std = doc["parameters"][name], doc["std"][name]
        true = truth[name.split(".")[0]]
        assert abs(value / true - 1) < 0.03, (name, value, true)
        assert abs(value - true) < 3 * std, (name, value, true, std)
    assert n_ok >= 4
    assert np.isfinite(doc["chi2"]) and doc["residual_rms_hz"] > 0


def _names(truth):
    return [f"{k}.stiffness" for k in truth]


def test_a_parameter_no_measured_mode_depends_on_is_not_identifiable(paper, tmp_path, capsys):
    """Only the two lowest modes: the wrist joints do not move them."""
    rng = np.random.default_rng(31)
    truth = _truth(paper, rng)
    data = _measure(paper, truth, rng.uniform(-2.5, 2.5, size=(8, 6)), 2, 1e-3, rng)
    path = tmp_path / "two.csv"
    write_modal_csv(data, path)
    assert main(["identify", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for name in ("theta5.stiffness", "theta6.stiffness"):
        assert doc["identifiable"][name] is False
        assert doc["std"][name] is None
        assert doc["parameters"][name] == doc["initial"][name]  # kept, not a guess


def test_mac_pairs_swapped_modes_and_warns(paper):
    """Measured mode numbers 2 and 3 swapped at one pose: shapes pair them back."""
    rng = np.random.default_rng(41)
    truth = _truth(paper, rng, spread=0.1)
    data = _measure(
        paper, truth, rng.uniform(-2.5, 2.5, size=(8, 6)), 4, 0.0, rng,
        shapes=("z_s", "theta1", "theta2", "theta3"),
    )  # fmt: skip
    mode = data.mode.copy()
    first = np.flatnonzero(data.pose == 0)
    mode[first[1]], mode[first[2]] = 3, 2
    swapped = ModalData(
        joint_names=data.joint_names, poses=data.poses, pose=data.pose, mode=mode,
        frequency_hz=data.frequency_hz, std_hz=data.std_hz, shape_dofs=data.shape_dofs,
        shapes=data.shapes,
    )  # fmt: skip
    res = fit(paper, swapped)
    assert res.chi2 < 1e-6
    assert any("mode-order crossing" in w for w in res.warnings)
    ok = res.identifiable
    err = res.values / _true_values(res.params, truth) - 1
    assert np.abs(err[ok]).max() < 1e-6


@pytest.mark.slow
def test_design_beats_random_sets_and_predicts_the_monte_carlo_std(paper):
    spec = paper.rigid()
    # theta6 is left out: the four lowest modes do not see it, and a fit that pins it at a
    # bound truncates its correlation with theta5 (the first-order prediction assumes none)
    joints = ["theta1", "theta2", "theta3", "theta4", "theta5"]
    plan = design(spec, 8, candidates=400, n_modes=4, seed=3, joints=joints)
    assert plan.d_criterion > plan.random_median_d
    assert plan.d_criterion >= np.max(plan.random_d)
    rng = np.random.default_rng(51)
    truth = {lk.name: lk.stiffness for lk in spec.links}
    clean = _measure(spec, truth, plan.poses, 4, 0.0, rng)
    f0 = clean.frequency_hz
    logs = []
    for _ in range(150):
        noisy = ModalData(
            joint_names=clean.joint_names, poses=clean.poses, pose=clean.pose,
            mode=clean.mode, frequency_hz=f0 * (1 + 1e-3 * rng.standard_normal(len(f0))),
            std_hz=1e-3 * f0,
        )  # fmt: skip
        logs.append(np.log(fit(spec, noisy, plan.params).values))
    mc = np.std(np.array(logs), axis=0, ddof=1)
    assert plan.expected_rel_std.max() < 0.05  # linear regime: the prediction is first order
    ratio = mc / plan.expected_rel_std
    assert np.all(np.abs(ratio - 1) < 0.2), ratio


def _write(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows))
    return path


Q = [0.3, -1.0, 1.2, -0.6, 1.1, 0.4]
HEADER = ["theta1", "theta2", "theta3", "theta4", "theta5", "theta6", "mode", "frequency_hz"]


@pytest.mark.parametrize(
    ("header", "rows", "needle"),
    [
        (HEADER, [[*Q, 9, 10.0]] * 1 + [[*Q, m, 5.0 * m] for m in range(1, 8)], "mode 9"),
        (HEADER[1:], [[*Q[1:], m, 5.0 * m] for m in range(1, 8)], "missing column 'theta1'"),
        (HEADER, [[*Q, m, -5.0 * m] for m in range(1, 8)], "must be positive"),
        (HEADER, [[*Q, m, "nan"] for m in range(1, 8)], "not a plain decimal"),
        (HEADER, [[*Q, m, 5.0 * m] for m in range(1, 4)], "cannot determine 7 parameters"),
        (HEADER + ["colour"], [[*Q, 1, 5.0, "red"]], "unknown column 'colour'"),
        (HEADER, [[*Q, 1, 5.0], [*Q, 1, 6.0]], "given twice"),
    ],
    ids=["mode-beyond-dofs", "joint-missing", "negative", "nan", "too-few", "unknown", "dup"],
)
def test_bad_data_exit_2_with_one_line(tmp_path, capsys, header, rows, needle):
    path = _write(tmp_path / "bad.csv", header, rows)
    assert main(["identify", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err
    assert "bad.csv" in err


def test_updated_model_file_is_written_and_reads_back(paper, tmp_path, capsys):
    rng = np.random.default_rng(61)
    truth = _truth(paper, rng)
    data = _measure(paper, truth, rng.uniform(-2.5, 2.5, size=(8, 6)), 4, 1e-3, rng)
    csv_path = tmp_path / "m.csv"
    write_modal_csv(data, csv_path)
    out = tmp_path / "updated.toml"
    assert main(["identify", str(csv_path), "-o", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    back = load_model(out)
    for link in back.links:
        assert link.stiffness == pytest.approx(doc["parameters"][f"{link.name}.stiffness"])
    assert back.isolator.stiffness == pytest.approx(doc["parameters"]["isolator.stiffness"])
    assert "# The seed paper's mobile manipulator" in out.read_text()  # comments kept


@pytest.mark.slow
def test_damping_ratios_are_fitted_with_the_stiffness(paper):
    """--params stiffness,damping: joint damping ratios from measured modal damping."""
    from identify_truth import truth_damping_ratios

    rng = np.random.default_rng(71)
    truth = _truth(paper, rng)
    ratios = {lk.name: lk.damping_ratio * rng.uniform(0.7, 1.3) for lk in paper.links}
    ratios["isolator"] = paper.isolator.damping_ratio * rng.uniform(0.7, 1.3)
    poses = rng.uniform(-2.5, 2.5, size=(8, 6))
    data = _measure(paper, truth, poses, 4, 0.0, rng)
    zeta = np.concatenate([truth_damping_ratios(paper, q, truth, ratios)[:4] for q in poses])
    damped = ModalData(
        joint_names=data.joint_names, poses=data.poses, pose=data.pose, mode=data.mode,
        frequency_hz=data.frequency_hz, std_hz=data.std_hz, damping_ratio=zeta,
        damping_std=0.01 * zeta,
    )  # fmt: skip
    params = select_parameters(paper, ("stiffness", "damping"))
    res = fit(paper, damped, params)
    true = np.array([(truth if p.kind == "stiffness" else ratios)[p.owner] for p in res.params])
    ok = res.identifiable
    assert any(p.kind == "damping_ratio" for p, o in zip(res.params, ok) if o)
    assert np.abs(res.values[ok] / true[ok] - 1).max() < 1e-6


def test_urdf_arm_model_file_is_updated_in_its_arm_stiffness_table(tmp_path):
    """The writer on an [arm.stiffness] table (ur5). The data here only exercise the writer
    (made by platvib's own model, they validate nothing about the estimator)."""
    from platvib.apps.identify import fit, simulate_modes, updated_spec
    from platvib.apps.identify.report import write_updated_model

    spec = load_model("ur5").rigid()
    params = select_parameters(spec, joints=["shoulder_lift_joint", "elbow_joint"])
    truth = updated_spec(spec, params, {p.name: 1.1 * p.value for p in params})
    q = np.random.default_rng(81).uniform(-2.0, 2.0, size=(4, 6))
    res = fit(spec, simulate_modes(truth, q, 3, rel_noise=1e-4, seed=1), params)
    assert res.identifiable.all()
    out = tmp_path / "ur5-updated.toml"
    written = write_updated_model(res, out)
    back = {j.name: j for j in load_model(out).joints}
    for p, rel in zip(params, res.rel_std):
        assert back[p.owner].stiffness == pytest.approx(written[p.name], rel=1e-12)
        assert abs(written[p.name] / (1.1 * p.value) - 1) < 3 * rel
    assert back["wrist_1_joint"].stiffness == 2800.0  # untouched


def test_design_from_the_command_line_and_a_sweep(tmp_path, capsys):
    from platvib.apps.sweep import sweep

    out = tmp_path / "sw"
    sweep("paper", out=out, samples=60, seed=1, rigid=True, fields=("f",))
    argv = ["identify", "paper", "--rigid", "--design", "6", "--candidates", str(out), "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["poses"]) == 6 and len(doc["poses"][0]) == 6
    assert doc["d_criterion"] > doc["random_median_d"]
    # a sweep's poses are screened: only those the robot can take are candidates
    assert doc["feasibility"]["drawn"] == 60
    assert doc["candidates"] == doc["feasibility"]["feasible"] < 60
    assert any("dropped" in w for w in doc["warnings"])
    assert set(doc["expected_std"]) == {f"theta{i}.stiffness" for i in range(1, 7)}
    assert main(["identify", "--design", "0"]) == 2
    assert "--design" in capsys.readouterr().err


@pytest.mark.slow
def test_figures_are_written(paper, tmp_path):
    from platvib.plot.identify import plot_design, plot_fit

    rng = np.random.default_rng(91)
    truth = _truth(paper, rng)
    res = fit(paper, _measure(paper, truth, rng.uniform(-2.5, 2.5, size=(4, 6)), 4, 1e-3, rng))
    plot_fit(res, truth={f"{k}.stiffness": v for k, v in truth.items()}, path=tmp_path / "f.png")
    plot_design(design(paper, 4, candidates=50, n_modes=4), path=tmp_path / "d.png")
    assert (tmp_path / "f.png").stat().st_size > 10_000
    assert (tmp_path / "d.png").stat().st_size > 10_000


def test_undecodable_csv_is_one_line(tmp_path, capsys):
    path = tmp_path / "bin.csv"
    path.write_bytes(b"theta1,\xff\xfe\n1,2\n")
    assert main(["identify", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a UTF-8" in err


@pytest.mark.slow
def test_a_damping_ratio_known_to_a_thousandth_is_kept_and_one_model_is_reported(
    paper, tmp_path, capsys
):
    """Issue 24.6: zeta 0.15 +- 0.003 (2 % relative) is determined; the old 1 % relative limit,
    sized for a stiffness, kept the model's 0.1. Printed, written and reported numbers are one
    model: the reported updated chi-square is recomputed here from the written file with the
    independent truth generator."""
    from identify_truth import truth_damping_ratios

    rng = np.random.default_rng(71)
    truth = _truth(paper, rng)
    ratios = {lk.name: 0.15 for lk in paper.links}
    ratios["isolator"] = 0.2
    poses = rng.uniform(-2.5, 2.5, size=(8, 6))
    data = _measure(paper, truth, poses, 4, 1e-3, rng)
    zeta = np.concatenate([truth_damping_ratios(paper, q, truth, ratios)[:4] for q in poses])
    zs = np.full_like(zeta, 0.006)
    damped = ModalData(
        joint_names=data.joint_names, poses=data.poses, pose=data.pose, mode=data.mode,
        frequency_hz=data.frequency_hz, std_hz=data.std_hz,
        damping_ratio=zeta + zs * rng.standard_normal(len(zeta)), damping_std=zs,
    )  # fmt: skip
    csv_path, out = tmp_path / "damped.csv", tmp_path / "updated.toml"
    write_modal_csv(damped, csv_path)
    args = ["identify", str(csv_path), "--params", "stiffness,damping", "-o", str(out)]
    assert main([*args, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    kept = [n for n, ok in doc["identifiable"].items() if not ok]
    assert kept, "the check of the updated chi-square needs a kept parameter"
    for j in ("theta1", "theta2", "theta3"):
        name = f"{j}.damping_ratio"
        value, std = doc["parameters"][name], doc["std"][name]
        assert doc["identifiable"][name], (name, doc["fitted"][name], doc["fitted_std"][name])
        assert doc["relative_std"][name] > 0.01  # the old limit would have kept 0.1
        assert abs(value - 0.15) < 3 * std and std < 0.005, (name, value, std)
    back = load_model(out)
    written = {f"{j.name}.damping_ratio": j.damping_ratio for j in back.joints}
    written |= {f"{j.name}.stiffness": j.stiffness for j in back.joints}
    written["isolator.stiffness"] = back.isolator.stiffness
    written["isolator.damping_ratio"] = back.isolator.damping_ratio
    for name, value in doc["parameters"].items():
        assert written[name] == pytest.approx(value, rel=1e-12), name
    # the chi-square of the written model, from the independent generator
    chi2 = 0.0
    for i, q in enumerate(damped.poses):
        rows = np.flatnonzero(damped.pose == i)
        f = truth_modes(back, q, {})[0][damped.mode[rows] - 1]
        z = truth_damping_ratios(back, q, {}, {})[damped.mode[rows] - 1]
        chi2 += np.sum(((f - damped.frequency_hz[rows]) / damped.std_hz[rows]) ** 2)
        chi2 += np.sum(((z - damped.damping_ratio[rows]) / zs[rows]) ** 2)
    assert doc["updated_chi2"] == pytest.approx(chi2, rel=1e-4)
    assert doc["updated_chi2"] != pytest.approx(doc["chi2"], rel=1e-3)
    assert main(args) == 0
    text = capsys.readouterr().out
    assert f"chi2 = {doc['updated_chi2']:.4g}" in text, text


Q_INF = ["1e999", -1.0, 1.2, -0.6, 1.1, 0.4]


@pytest.mark.parametrize(
    ("header", "rows", "needle"),
    [
        (HEADER, [[*Q_INF, m, 5.0 * m] for m in range(1, 8)], "not a finite number"),
        (
            HEADER + ["shape_theta2"],
            [[*Q, m, 5.0 * m, "1e999"] for m in range(1, 8)],
            "not a finite number",
        ),
        (
            HEADER + ["std_hz"],
            [[*Q, m, 5.0 * m, "1e-300"] for m in range(1, 8)],
            "not a measurement's standard deviation",
        ),
    ],
    ids=["inf-pose", "inf-shape", "tiny-std"],
)
def test_non_finite_cells_and_a_vanishing_std_are_one_line(tmp_path, capsys, header, rows, needle):
    """Issue 24.14: 1e999 reads as inf; std_hz = 1e-300 overflowed the chi-square."""
    path = _write(tmp_path / "bad.csv", header, rows)
    assert main(["identify", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "bad.csv" in err, err


@pytest.mark.parametrize("joint", ["pose", "shape_z_s", "mode"])
def test_a_joint_named_like_a_csv_column_is_refused(tmp_path, capsys, joint):
    """A joint called ``pose`` was a KeyError, ``shape_z_s`` was read as a mode shape."""
    from platvib.model.spec import resolve_model_path

    text = resolve_model_path("paper").read_text().replace('"theta2"', f'"{joint}"')
    assert f'"{joint}"' in text
    model = tmp_path / "named.toml"
    model.write_text(text)
    header = ["theta1", joint, *HEADER[2:]]
    path = _write(tmp_path / "m.csv", header, [[*Q, m, 5.0 * m] for m in range(1, 8)])
    assert main(["identify", str(model), str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "named like a column" in err, err


def test_the_candidate_count_is_capped_in_memory_terms(capsys):
    assert main(["identify", "--design", "5", "--candidates", "1e6"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "GB" in err and "--candidates" in err, err
