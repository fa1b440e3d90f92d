"""Isolator search: fast evaluation = re-linearisation, optimum vs brute force, constraints, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from platvib.analysis.excitation import iso8608
from platvib.analysis.frf import frf
from platvib.analysis.linear import linearize
from platvib.apps.isolation import (
    IsolatorProblem,
    SearchBounds,
    design_isolator,
    prepare_spec,
    sample_configurations,
)
from platvib.cli import main
from platvib.errors import ArgumentError
from platvib.model.spec import load_model

FREQ = np.geomspace(1.0, 100.0, 200)
CONFIGS = ["default", "folded"]


@pytest.fixture(scope="module")
def paper():
    return load_model("paper")


def run_cli(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


# --------------------------------------------------------------------------- fast = full


@pytest.mark.parametrize("tyre, reference", [(None, None), (4.0e5, None), (None, 1e6)])
def test_fast_responses_equal_a_fresh_linearisation(paper, tyre, reference):
    """Only the z_s entries of K and C depend on the isolator: the Sherman-Morrison update
    equals linearising the model with that isolator, gravity stiffness included, also far
    from the reference isolator."""
    spec = prepare_spec(paper, tyre_stiffness=tyre)
    problem = IsolatorProblem(spec, CONFIGS, frequency_hz=FREQ, reference_stiffness=reference)
    for k, c in [(1e3, 10.0), (2.0e4, 300.0), (1.5e5, 2531.6), (3.0e6, 4.0e4), (6.0e4, 0.0)]:
        fast = problem.response(k, c)
        fast_rms = problem.response(k, c, "rms")
        for i, q in enumerate(problem.qs):
            lin = linearize(spec.with_isolator(stiffness=k, damping=c), q)
            full = frf(lin, "ee_z", FREQ).response[0]
            assert np.max(np.abs(fast[i] - full)) <= 1e-9 * np.max(np.abs(full))
            full = frf(lin, "ee_z", problem.rms_frequency_hz).response[0]
            assert np.max(np.abs(fast_rms[i] - full)) <= 1e-9 * np.max(np.abs(full))
            mod = problem.linear_model(i, k, c)
            assert np.allclose(mod.K, lin.K, rtol=1e-12, atol=1e-9)
            assert np.allclose(mod.C, lin.C, rtol=1e-12, atol=1e-9)


def rocking_paper():
    """The built-in model rocking (heave, pitch, roll) on four unequal mounts and wheels."""
    import copy

    import tomllib

    from platvib.model.spec import BUILTIN_DIR, parse_model

    doc = copy.deepcopy(tomllib.loads((BUILTIN_DIR / "paper.toml").read_text()))
    corners = [(sx * 0.4, sy * 0.3) for sx in (1, -1) for sy in (1, -1)]
    doc["platform"]["motion"] = "heave-pitch-roll"
    doc["platform"]["wheels"] = [{"xyz": [x, y, -0.2]} for x, y in corners]
    iso = doc["isolator"]
    del iso["stiffness"], iso["damping_ratio"]
    iso["mounts"] = [
        {"xyz": [x, y, -0.15], "stiffness": k, "damping_ratio": 0.2}
        for (x, y), k in zip(corners, (3.0e4, 4.0e4, 3.5e4, 4.5e4))
    ]
    return parse_model(doc, source="rocking.toml")


@pytest.mark.slow
def test_fast_responses_of_a_rocking_platform():
    """With pitch and roll the mounts act on (z_s, pitch_s, roll_s): a rank-3 (Woodbury)
    update, still equal to linearising the model with the scaled mounts."""
    spec = rocking_paper()
    problem = IsolatorProblem(spec, CONFIGS, frequency_hz=FREQ)
    assert problem.rank == 3
    assert [problem.linear[0].free_names[i] for i in problem.index] == ["z_s", "pitch_s", "roll_s"]
    for k, c in [(5e4, 800.0), (1.5e5, 2531.6), (2.0e6, 3.0e4)]:
        fast = problem.response(k, c)
        for i, q in enumerate(problem.qs):
            lin = linearize(spec.with_isolator(stiffness=k, damping=c), q)
            full = frf(lin, "ee_z", FREQ).response[0]
            assert np.max(np.abs(fast[i] - full)) <= 1e-9 * np.max(np.abs(full))
    d = design_isolator(spec, CONFIGS, frequency_hz=FREQ, tradeoff_points=0)
    assert d.verification() < 1e-9 and d.static_sag_m <= 0.02 * (1 + 1e-12)


def test_damping_ratio_uses_the_sprung_mass(paper):
    problem = IsolatorProblem(paper, ["default"], frequency_hz=FREQ)
    m = paper.platform.mass + sum(link.mass for link in paper.links)
    assert problem.sprung_mass == pytest.approx(m, rel=1e-12)
    assert problem.damping(1.5e5, 0.2) == pytest.approx(2 * 0.2 * math.sqrt(1.5e5 * m), rel=1e-14)
    assert problem.static_sag(1.5e5) == pytest.approx(m * 9.81 / 1.5e5, rel=1e-14)


# --------------------------------------------------------------------------- optimum


def brute_force(spec, configs, objective, ks, cs, bounds, psd=None):
    """Worst case over configurations, minimised over a (k, c) grid (feasible points only).

    Each stiffness is linearised afresh (damping 0); every damping of the grid is then put on
    the z_s diagonal of C and the responses of all (c, f) are solved in one batch.
    """
    m = spec.platform.mass + sum(link.mass for link in spec.links)
    qs = [spec.configuration(name) for name in configs]
    if objective == "peak":
        freq = FREQ
    else:
        freq = np.geomspace(1.0, 100.0, 1201)  # trapezoid rule, independent of the package
        g = psd(freq)
    w = 2 * math.pi * freq
    best = math.inf
    for k in ks:
        if m * 9.81 / k > bounds.max_sag * (1 + 1e-12) or not bounds.k_min <= k <= bounds.k_max:
            continue
        zeta = cs / (2 * math.sqrt(k * m))
        c_ok = cs[(zeta >= bounds.zeta_min) & (zeta <= bounds.zeta_max)]
        if c_ok.size == 0:
            continue
        worst = np.zeros(c_ok.size)
        for q in qs:
            lin = linearize(spec.with_isolator(stiffness=k, damping=0.0), q)
            s = lin.free_names.index("z_s")
            rows, direct = lin.output_map(["ee_z"])
            for j0 in range(0, c_ok.size, 8):
                cc = c_ok[j0 : j0 + 8]
                damp = np.broadcast_to(lin.C, (cc.size,) + lin.C.shape).copy()
                damp[:, s, s] += cc
                jw = 1j * w[None, :, None, None]
                dyn = lin.K + jw * damp[:, None] + jw**2 * lin.M
                rhs = lin.b_k + 1j * w[:, None] * lin.b_c - (w**2)[:, None] * lin.b_m
                x = np.linalg.solve(
                    dyn, np.broadcast_to(rhs[None, :, :, None], dyn.shape[:3] + (1,))
                )
                h = np.abs(x[..., 0] @ rows[0] + direct[0])
                if objective == "peak":
                    value = h.max(axis=1)
                else:
                    value = np.sqrt(np.trapezoid(h**2 * g, freq, axis=1))
                worst[j0 : j0 + 8] = np.maximum(worst[j0 : j0 + 8], value)
        best = min(best, float(worst.min()))
    return best


def feasible_grid(spec, bounds, nk, nc):
    m = spec.platform.mass + sum(link.mass for link in spec.links)
    k_lo = max(bounds.k_min, m * 9.81 / bounds.max_sag)
    ks = np.geomspace(k_lo, bounds.k_max, nk)
    cs = np.geomspace(
        2 * bounds.zeta_min * math.sqrt(k_lo * m), 2 * bounds.zeta_max * math.sqrt(ks[-1] * m), nc
    )
    return ks, cs


@pytest.mark.slow
def test_peak_optimum_within_one_percent_of_brute_force(paper):
    bounds = SearchBounds(k_min=1e4, k_max=2e6, max_sag=0.02)
    design = design_isolator(paper, CONFIGS, frequency_hz=FREQ, bounds=bounds, tradeoff_points=0)
    ks, cs = feasible_grid(paper, bounds, 16, 400)
    brute = brute_force(paper, CONFIGS, "peak", ks, cs, bounds)
    assert design.value <= brute * 1.01
    assert design.value >= brute * 0.99  # a fine grid: a much lower value would be a bug
    # the reported value is the true peak of the model with the recommended isolator (a
    # fresh linearisation, sampled 200 times finer than the search grid)
    assert design.verification() < 1e-9
    dense = np.geomspace(1.0, 100.0, 40001)
    worst = max(
        frf(linearize(design.spec, paper.configuration(n)), "ee_z", dense).magnitude().max()
        for n in CONFIGS
    )
    assert worst == pytest.approx(design.value, rel=1e-6)
    assert design.static_sag_m <= bounds.max_sag * (1 + 1e-12)
    assert bounds.zeta_min <= design.damping_ratio <= bounds.zeta_max
    assert design.after.peak_transmissibility == pytest.approx(design.value, rel=1e-12)


@pytest.mark.slow
def test_rms_optimum_within_one_percent_of_brute_force(paper):
    psd = iso8608("C", 1.0)
    bounds = SearchBounds(k_min=1e4, k_max=2e6, max_sag=0.02)
    design = design_isolator(
        paper, ["default"], objective="rms", psd=psd, bounds=bounds, tradeoff_points=0
    )
    ks, cs = feasible_grid(paper, bounds, 12, 40)
    brute = brute_force(paper, ["default"], "rms", ks, cs, bounds, psd=psd)
    assert brute * 0.99 <= design.value <= brute * 1.01
    assert design.after.rms_displacement_m == pytest.approx(design.value, rel=1e-12)
    assert design.problem.rms_convergence(design.stiffness, design.damping) < 1e-6
    assert design.static_sag_m <= bounds.max_sag * (1 + 1e-12)


@pytest.mark.slow
def test_tightening_the_sag_limit_never_lowers_the_objective(paper):
    values = []
    for sag in (0.05, 0.03, 0.02, 0.012, 0.008, 0.005):
        bounds = SearchBounds(k_min=1e4, k_max=5e6, max_sag=sag)
        d = design_isolator(paper, CONFIGS, frequency_hz=FREQ, bounds=bounds, tradeoff_points=0)
        assert d.static_sag_m <= sag * (1 + 1e-12)
        values.append(d.value)
    assert all(b >= a for a, b in zip(values, values[1:])), values


@pytest.mark.slow
def test_active_constraints_and_tradeoff(paper):
    bounds = SearchBounds(k_min=1e4, k_max=2e6, max_sag=0.02)
    d = design_isolator(paper, ["default"], frequency_hz=FREQ, bounds=bounds, tradeoff_points=9)
    assert "max_sag" in d.active_constraints
    assert d.static_sag_m == pytest.approx(0.02, rel=1e-6)
    # a stiffness floor above the sag limit is the active one instead
    stiff = SearchBounds(k_min=4e5, k_max=2e6, max_sag=0.02)
    d2 = design_isolator(paper, ["default"], frequency_hz=FREQ, bounds=stiff, tradeoff_points=0)
    assert "k_min" in d2.active_constraints and "max_sag" not in d2.active_constraints
    assert d2.stiffness == pytest.approx(4e5, rel=1e-6) and d2.value >= d.value
    # the damping-ratio bounds are honoured when they bind
    narrow = SearchBounds(k_min=1e4, k_max=2e6, zeta_min=0.05, zeta_max=0.1)
    d3 = design_isolator(paper, ["default"], frequency_hz=FREQ, bounds=narrow, tradeoff_points=0)
    assert "damping_ratio_max" in d3.active_constraints
    assert d3.damping_ratio == pytest.approx(0.1, rel=1e-6)
    t = d.tradeoff
    assert t.stiffness.shape == t.value.shape == t.static_sag_m.shape == (9,)
    assert np.all(np.diff(t.stiffness) > 0)
    assert np.allclose(t.static_sag_m, d.problem.weight / t.stiffness)
    assert np.array_equal(t.feasible, t.static_sag_m <= 0.02)
    # the trade-off at any feasible stiffness is no better than the optimum
    assert np.all(t.value[t.feasible] >= d.value * (1 - 1e-9))


def test_infeasible_bounds():
    with pytest.raises(ArgumentError, match="k_min"):
        SearchBounds(k_min=1e6, k_max=1e5)
    with pytest.raises(ArgumentError, match="zeta_min"):
        SearchBounds(zeta_min=0.5, zeta_max=0.2)
    with pytest.raises(ArgumentError, match="needs k >="):
        SearchBounds(k_max=1e4, max_sag=0.02).stiffness_range(2600.0)
    with pytest.raises(ArgumentError):
        SearchBounds(max_sag=-0.01)


def test_a_statically_unstable_configuration_is_refused_by_name(paper):
    """A soft shoulder under gravity leaning over: the design refuses that configuration by
    its name, with the stiffness eigenvalue and the cause (the one message of
    analysis.statespace), before any isolator is searched."""
    import dataclasses

    from platvib.errors import UnstableError

    links = list(paper.links)
    soft = dataclasses.replace(links[1], stiffness=links[1].stiffness * 1e-4)
    spec = dataclasses.replace(paper, links=(links[0], soft, *links[2:]))
    lean = (0.0, -1.2, 0.0, 0.0, 0.0, 0.0)
    assert np.linalg.eigvalsh(linearize(spec, list(lean)).K)[0] < 0  # the premise
    with pytest.raises(
        UnstableError,
        match=r"configuration 'lean' is statically unstable: the stiffness matrix has the "
        r"eigenvalue -[0-9.e+-]+ \(the gravity stiffness exceeds the springs\)",
    ):
        design_isolator(spec, [("lean", lean)], frequency_hz=FREQ, tradeoff_points=0)


@pytest.mark.slow
def test_model_without_isolator(paper):
    rigid = paper.rigid()
    with pytest.raises(ArgumentError, match="isolator_mass"):
        design_isolator(rigid, ["default"])
    d = design_isolator(
        rigid, ["default"], isolator_mass=30.0, frequency_hz=FREQ, tradeoff_points=0
    )
    assert d.before.label == "rigid wheels" and d.before.stiffness is None
    assert d.problem.input_name == "z_u"
    assert d.after.peak_transmissibility < d.before.peak_transmissibility


def test_samples_are_seeded(paper):
    a = sample_configurations(paper, 5, seed=3)
    b = sample_configurations(paper, 5, seed=3)
    c = sample_configurations(paper, 5, seed=4)
    assert a == b and a != c and len(a) == 5
    for _, q in a:
        assert all(-math.pi <= v <= math.pi for v in q)


# --------------------------------------------------------------------------- CLI


@pytest.mark.slow
def test_cli_json_and_plots(capsys, tmp_path):
    status, out, err = run_cli(
        capsys, "isolate", "--configs", "default,folded", "--out", str(tmp_path), "--json"
    )
    assert status == 0, err
    doc = json.loads(out)
    for key in (
        "stiffness",
        "damping",
        "damping_ratio",
        "static_sag_m",
        "objective",
        "value",
        "before",
        "after",
        "active_constraints",
    ):
        assert key in doc
    assert doc["objective"] == "peak" and doc["active_constraints"] == ["max_sag"]
    assert doc["static_sag_m"] <= 0.02 * (1 + 1e-12)
    for side in ("before", "after"):
        for key in (
            "isolator_frequency_hz",
            "first_arm_frequency_hz",
            "peak_transmissibility",
            "peak_frequency_hz",
            "rms_displacement_m",
            "rms_acceleration_m_s2",
            "static_sag_m",
        ):
            assert key in doc[side]
    assert doc["after"]["peak_transmissibility"] < doc["before"]["peak_transmissibility"]
    for name in ("isolate_bode.png", "isolate_tradeoff.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    assert "wrote" in err


def test_cli_table_rms_tyre_and_samples(capsys):
    status, out, err = run_cli(
        capsys,
        "isolate",
        "--objective",
        "rms",
        "--iso-class",
        "d",
        "--speed",
        "2",
        "--tyre",
        "5e5",
        "--samples",
        "3",
        "--seed",
        "1",
        "--no-plots",
    )
    assert status == 0, err
    assert "input z_g" in out and "ISO 8608 class D at 2 m/s" in out
    assert "active constraints:" in out and "static sag" in out and "3 configuration(s)" in out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--rigid"], "--isolator-mass"),
        (["--iso-class", "K"], "--iso-class"),
        (["--speed", "-1"], "--speed"),
        (["--k-max", "1e4"], "infeasible"),
        (["--k-min", "1e6", "--k-max", "1e5"], "infeasible"),
        (["--zeta-min", "0.6", "--zeta-max", "0.3"], "infeasible"),
        (["--configs", "nowhere"], "unknown configuration"),
        (["--configs", "default", "--samples", "3"], "not both"),
        (["--fmin", "10", "--fmax", "5"], "fmin"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(capsys, argv, needle):
    status, out, err = run_cli(capsys, "isolate", "--no-plots", *argv)
    assert status == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err


@pytest.mark.slow
def test_cli_adds_an_isolator_to_rigid_wheels(capsys):
    status, out, err = run_cli(
        capsys, "isolate", "--rigid", "--isolator-mass", "30", "--no-plots", "--json"
    )
    assert status == 0, err
    doc = json.loads(out)
    assert doc["before"]["label"] == "rigid wheels" and doc["before"]["stiffness"] is None
    assert doc["input"] == "z_u" and doc["after"]["stiffness"] == doc["stiffness"]
    assert doc["rms_half_grid_change"] < 1e-6


def test_cli_psd_table_equals_the_iso_class(capsys, tmp_path):
    """A CSV table of the ISO 8608 class D PSD (power law: log-log exact) gives the same design."""
    iso = iso8608("D", 1.5)
    freq = np.geomspace(0.5, 200.0, 5)
    table = tmp_path / "floor.csv"
    table.write_text(
        "frequency_hz,psd\n" + "".join(f"{float(f)!r},{float(iso(f))!r}\n" for f in freq)
    )
    common = ["isolate", "--objective", "rms", "--no-plots", "--json", "--speed", "1.5"]
    status, out, err = run_cli(capsys, *common, "--iso-class", "D")
    assert status == 0, err
    by_class = json.loads(out)
    status, out, err = run_cli(capsys, *common, "--psd", str(table))
    assert status == 0, err
    by_table = json.loads(out)
    assert by_table["value"] == pytest.approx(by_class["value"], rel=1e-9)
    assert by_table["stiffness"] == pytest.approx(by_class["stiffness"], rel=1e-6)
    status, out, err = run_cli(capsys, *common, "--psd", str(table), "--fmax", "300")
    assert status == 2 and "covers" in err and len(err.strip().splitlines()) == 1


def test_cli_says_when_the_current_isolator_breaks_the_sag_limit(paper, capsys):
    """Issue 24.7: the current sag m g / k (here from the masses by hand: 17.5 mm) breaks
    --max-sag 15 mm; the search keeps to the limit, so its design is worse than the current
    isolator in its own objective. Both facts are warned, in JSON too; not at 20 mm."""
    m = paper.platform.mass + sum(lk.mass for lk in paper.links)
    sag = m * paper.gravity / paper.isolator.stiffness
    assert 0.015 < sag < 0.02
    status, out, err = run_cli(
        capsys, "isolate", "--objective", "acc", "--max-sag", "0.015", "--no-plots", "--json"
    )
    assert status == 0
    doc = json.loads(out)
    assert doc["before"]["static_sag_m"] == pytest.approx(sag, rel=1e-6)
    broken = [w for w in doc["warnings"] if "breaks the constraints" in w]
    assert broken and f"{1e3 * sag:.4g} mm exceeds --max-sag 15 mm" in broken[0], doc["warnings"]
    b, a = doc["before"]["rms_acceleration_m_s2"], doc["after"]["rms_acceleration_m_s2"]
    assert a > b  # the premise: the design is worse in its own objective
    worse = [w for w in doc["warnings"] if "in its own objective" in w]
    assert worse and f"({b:.4g} -> {a:.4g})" in worse[0], doc["warnings"]
    status, out, err = run_cli(
        capsys, "isolate", "--objective", "acc", "--max-sag", "0.02", "--no-plots", "--json"
    )
    doc = json.loads(out)
    assert not [w for w in doc["warnings"] if "breaks the constraints" in w], doc["warnings"]


def test_the_peak_grid_is_capped_in_memory_terms(capsys):
    """Issue 24.15: --points 1e6 took 2.6 GB and 85 s; now one line naming the cap."""
    status, out, err = run_cli(capsys, "isolate", "--points", "1000000", "--no-plots")
    assert status == 2 and err.count("\n") == 1 and "GB" in err and "--points" in err, err
