"""Mount search of a rocking platform (issue 5): symmetric mounts, the tool's 3-D RMS.

The search (``mounts="symmetric"``: one k and one c for every mount; ``objective="rms3d"``:
``sqrt(rms_x^2 + rms_y^2 + rms_z^2)`` of the tool on an ISO 8608 floor driven over as a
travelling profile) against a brute-force grid written here, the sag limit, the fast
Woodbury path against fresh linearisations, the 3-D RMS against a direct numerical
integration written here, and the command line.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from platvib.analysis.excitation import iso8608
from platvib.analysis.frf import frf_wheels
from platvib.analysis.linear import linearize
from platvib.apps.isolation import IsolatorProblem, SearchBounds, design_isolator
from platvib.cli import main
from platvib.errors import ArgumentError
from platvib.model.spec import BUILTIN_DIR, load_model, parse_model

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

TWO_PI = 2.0 * math.pi
CORNERS = [(sx * 0.4, sy * 0.3) for sx in (1, -1) for sy in (1, -1)]
UNEQUAL = (3.0e4, 4.0e4, 3.5e4, 4.5e4)
CONFIGS = ["default", "folded"]
SPEED = 1.5
PSD = iso8608("C", SPEED)


def rocking_doc(stiffness=UNEQUAL) -> dict:
    """The built-in model rocking on four wheels at (+-0.4, +-0.3) m, a mount above each."""
    doc = copy.deepcopy(tomllib.loads((BUILTIN_DIR / "paper.toml").read_text()))
    doc["platform"]["motion"] = "heave-pitch-roll"
    doc["platform"]["wheels"] = [{"xyz": [x, y, -0.2]} for x, y in CORNERS]
    iso = doc["isolator"]
    del iso["stiffness"], iso["damping_ratio"]
    iso["mounts"] = [
        {"xyz": [x, y, -0.15], "stiffness": k, "damping_ratio": 0.2}
        for (x, y), k in zip(CORNERS, stiffness)
    ]
    return doc


@pytest.fixture(scope="module")
def spec():
    return parse_model(rocking_doc(), source="rocking.toml")


def sprung_mass(spec) -> float:
    return spec.platform.mass + sum(link.mass for link in spec.links)


# --------------------------------------------------------------------------- written here


def track_power(lin, freq, speed, coherence):
    """|H|^2-weights of the travelling profile per tool axis, by hand: per-wheel solves of
    M q'' + C q' + K q = B_k w + B_c w' + B_m w'', each wheel delayed by its distance behind
    the front axle, left (y > 0) and right tracks with coherence gamma. Shape (3, F)."""
    omega = TWO_PI * freq
    jw = 1j * omega[:, None, None]
    dyn = lin.K + jw * lin.C + jw**2 * lin.M
    rhs = lin.B_k + jw * lin.B_c + jw**2 * lin.B_m
    x = np.linalg.solve(dyn, rhs)  # (F, n, wheels)
    h = np.einsum("pn,fnk->pkf", lin.tool_jacobian, x) + lin.tool_input_matrix[:, :, None]
    xs = np.array([c[0] for c in CORNERS])
    delay = (xs.max() - xs) / speed
    h = h * np.exp(-1j * np.outer(delay, omega))[None]
    left = np.array([c[1] > 0 for c in CORNERS])
    hl, hr = h[:, left].sum(axis=1), h[:, ~left].sum(axis=1)
    return np.abs(hl) ** 2 + np.abs(hr) ** 2 + 2 * coherence * np.real(hl * np.conj(hr))


def brute_force(spec, configs, bounds, nk, nz, coherence=0.0):
    """Worst case over configurations of the 3-D RMS, minimised over a grid of total
    stiffness x damping ratio (feasible points only). Each mount stiffness is linearised
    afresh with damping 0; the mount damping c G is put on the (z_s, pitch_s, roll_s) block
    by hand, G = sum_i [1, -x_i, y_i]^T [1, -x_i, y_i]. Trapezoid rule on 1201 log points."""
    m = sprung_mass(spec)
    n_m = len(CORNERS)
    rows = np.array([[1.0, -x, y] for x, y in CORNERS])
    g_mat = rows.T @ rows
    freq = np.geomspace(1.0, 100.0, 1201)
    psd = PSD(freq)
    k_lo = max(bounds.k_min, m * 9.81 / bounds.max_sag)
    ks = np.geomspace(k_lo, bounds.k_max, nk)
    zetas = np.linspace(bounds.zeta_min, bounds.zeta_max, nz)
    best = (math.inf, None, None)
    for k in ks:
        worst = np.zeros(nz)
        for name in configs:
            lin0 = linearize(spec.with_mounts(stiffness=k / n_m, damping=0.0), config=name)
            idx = [lin0.free_names.index(n) for n in ("z_s", "pitch_s", "roll_s")]
            for j, zeta in enumerate(zetas):
                c_each = 2 * zeta * math.sqrt(k * m) / n_m
                damp = lin0.C.copy()
                damp[np.ix_(idx, idx)] += c_each * g_mat
                power = track_power(_with(lin0, C=damp), freq, SPEED, coherence)  # (3, F)
                ms = np.trapezoid(power * psd, freq, axis=1)
                worst[j] = max(worst[j], math.sqrt(ms.sum()))
        j = int(np.argmin(worst))
        if worst[j] < best[0]:
            best = (float(worst[j]), float(k), float(zetas[j]))
    return best


def _with(lin, **changes):
    import dataclasses

    return dataclasses.replace(lin, _cache={}, **changes)


# --------------------------------------------------------------------------- the search


@pytest.mark.slow
def test_symmetric_rms3d_within_one_percent_of_brute_force(spec):
    bounds = SearchBounds(k_min=1e4, k_max=2e6, max_sag=0.05)
    d = design_isolator(
        spec, CONFIGS, objective="rms3d", psd=PSD, bounds=bounds, mounts="symmetric",
        tradeoff_points=0,
    )  # fmt: skip
    brute, k_b, z_b = brute_force(spec, CONFIGS, bounds, 14, 25)
    assert brute * 0.99 <= d.value <= brute * 1.01, (d.value, brute, d.stiffness, k_b, z_b)
    # one k and one c for every mount, totals as reported
    mounts = d.spec.isolator.mounts
    assert len({m.stiffness for m in mounts}) == 1 and len({m.damping for m in mounts}) == 1
    assert math.fsum(m.stiffness for m in mounts) == pytest.approx(d.stiffness, rel=1e-12)
    assert math.fsum(m.damping for m in mounts) == pytest.approx(d.damping, rel=1e-12)
    assert d.mount_stiffness == (d.stiffness / 4,) * 4
    # the value is the worst configuration's 3-D RMS, and composes from the axes
    a = d.after
    assert a.rms_3d_m == pytest.approx(d.value, rel=1e-12)
    assert math.hypot(a.rms_ee_x_m, a.rms_ee_y_m, a.rms_ee_z_m) == pytest.approx(
        a.rms_3d_m, rel=1e-12
    )
    per_config = d.problem.values(d.stiffness, d.damping)
    assert per_config.max() == pytest.approx(d.value, rel=1e-12)
    assert a.rms_3d_configuration == CONFIGS[int(np.argmax(per_config))]
    # the sag limit: m g / sum k of the sprung body
    sag = sprung_mass(spec) * 9.81 / math.fsum(m.stiffness for m in mounts)
    assert sag == pytest.approx(d.static_sag_m, rel=1e-12)
    assert sag <= bounds.max_sag * (1 + 1e-12)
    assert d.problem.tool3d_convergence(d.stiffness, d.damping) < 1e-4


@pytest.mark.slow
def test_sag_limit_and_tightening_never_lowers_the_objective(spec):
    values = []
    for sag in (0.05, 0.02, 0.01, 0.005):
        bounds = SearchBounds(k_min=1e4, k_max=5e6, max_sag=sag)
        d = design_isolator(
            spec, ["default"], objective="rms3d", psd=PSD, bounds=bounds, mounts="symmetric",
            tradeoff_points=0,
        )  # fmt: skip
        assert d.static_sag_m <= sag * (1 + 1e-12)
        values.append(d.value)
        if "max_sag" in d.active_constraints:
            assert d.static_sag_m == pytest.approx(sag, rel=1e-6)
    assert all(b >= a * (1 - 1e-12) for a, b in zip(values, values[1:])), values
    assert values[-1] > values[0]  # the limit bites: a stiffer isolator passes more ground


def test_fast_path_equals_fresh_linearisation_at_the_answer(spec):
    d = design_isolator(
        spec, CONFIGS, objective="rms3d", psd=PSD, mounts="symmetric", tradeoff_points=0,
        track_coherence=0.3,
    )  # fmt: skip
    p = d.problem
    k_each, c_each = d.stiffness / 4, d.damping / 4
    fast = p.tool_responses(d.stiffness, d.damping)
    for i, name in enumerate(CONFIGS):
        fresh_lin = linearize(spec.with_mounts(stiffness=k_each, damping=c_each), config=name)
        quick = p.linear_model(i, d.stiffness, d.damping)
        for key in ("K", "C", "K_spring"):
            a, b = getattr(quick, key), getattr(fresh_lin, key)
            assert np.max(np.abs(a - b)) <= 1e-12 * np.abs(b).max()
        # the per-wheel responses of the fresh model, combined by hand into the columns
        h_w = frf_wheels(fresh_lin, ["ee_x", "ee_y", "ee_z"], p.rms_frequency_hz)
        xs = np.array([c[0] for c in CORNERS])
        delayed = np.exp(-1j * np.outer((xs.max() - xs) / SPEED, TWO_PI * p.rms_frequency_hz))
        left = np.array([c[1] > 0 for c in CORNERS])
        hl = np.einsum("pkf,kf->pf", h_w[:, left], delayed[left])
        hr = np.einsum("pkf,kf->pf", h_w[:, ~left], delayed[~left])
        for col, ref in enumerate((hl + hr, hl - hr)):
            err = np.max(np.abs(fast[:, col, i] - ref)) / np.max(np.abs(ref))
            assert err <= 1e-9
    assert d.verification() < 1e-9
    # the scaled search's fast path too (rank-3 update keeping the model's ratios)
    q = IsolatorProblem(spec, ["folded"], objective="rms3d", psd=PSD)
    for k, c in ((8e4, 1500.0), (6e5, 9000.0)):
        lin = linearize(spec.with_isolator(stiffness=k, damping=c), config="folded")
        ref = p.direct_tool_responses(lin)
        got = q.tool_responses(k, c)[:, :, 0]
        assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_rms3d_against_direct_numerical_integration(spec):
    """One configuration: the 3-D RMS of the answer, and of the current and rigid models,
    against per-wheel solves and a trapezoid rule on 20001 log points written here."""
    d = design_isolator(
        spec, ["folded"], objective="rms3d", psd=PSD, mounts="symmetric", tradeoff_points=0
    )
    freq = np.geomspace(1.0, 100.0, 20001)
    for report, model in (
        (d.after, d.spec),
        (d.before, spec),  # the model's own unequal mounts
        (d.rigid, spec.rigid()),
    ):
        lin = linearize(model, config="folded")
        ms = np.trapezoid(track_power(lin, freq, SPEED, 0.0) * PSD(freq), freq, axis=1)
        got = np.array([report.rms_ee_x_m, report.rms_ee_y_m, report.rms_ee_z_m]) ** 2
        np.testing.assert_allclose(got, ms, rtol=1e-5)
        assert report.rms_3d_m == pytest.approx(math.sqrt(ms.sum()), rel=1e-5)
    assert d.before.stiffness == pytest.approx(sum(UNEQUAL), rel=1e-12)


def test_scaled_and_symmetric_agree_on_equal_mounts():
    """With equal mounts, scaling them together is the symmetric search."""
    equal = parse_model(rocking_doc((3.75e4,) * 4), source="equal.toml")
    kw = dict(objective="rms3d", psd=PSD, frequency_hz=np.geomspace(1, 100, 50))
    a = IsolatorProblem(equal, ["default"], mounts="scaled", **kw)
    b = IsolatorProblem(equal, ["default"], mounts="symmetric", **kw)
    for k, zeta in ((5e4, 0.1), (2e5, 0.4), (1e6, 0.9)):
        assert a.objective(k, zeta) == pytest.approx(b.objective(k, zeta), rel=1e-9)


def test_coherence_one_is_the_single_profile(spec):
    """gamma = 1: both tracks the same profile, S_y = S |sum_i H_i e^{-i w tau_i}|^2."""
    p = IsolatorProblem(spec, ["default"], objective="rms3d", psd=PSD, track_coherence=1.0)
    k, c = 1.5e5, 2500.0
    lin = linearize(spec.with_isolator(stiffness=k, damping=c))
    power = track_power(lin, p.rms_frequency_hz, SPEED, 1.0)
    ms = (power * PSD(p.rms_frequency_hz)) @ p.rms_weights
    np.testing.assert_allclose(p.tool_mean_squares(k, c)[:, 0], ms, rtol=1e-9)


# --------------------------------------------------------------------------- API and CLI


def test_bad_input_api():
    paper = load_model("paper")
    with pytest.raises(ArgumentError, match="rms3d"):
        design_isolator(paper, ["default"], objective="rms3d")
    with pytest.raises(ArgumentError, match="symmetric"):
        design_isolator(paper, ["default"], mounts="symmetric")
    rock = parse_model(rocking_doc(), source="rocking.toml")
    with pytest.raises(ArgumentError, match="valid: scaled, symmetric"):
        IsolatorProblem(rock, ["default"], mounts="equal")
    with pytest.raises(ArgumentError, match="coherence"):
        IsolatorProblem(rock, ["default"], objective="rms3d", track_coherence=1.5)


def write_model(tmp_path):
    text = (BUILTIN_DIR / "paper.toml").read_text()
    wheels = "".join(f"[[platform.wheels]]\nxyz = [{x}, {y}, -0.2]\n" for x, y in CORNERS)
    text = text.replace("height = 0.2\n", f'height = 0.2\nmotion = "heave-pitch-roll"\n{wheels}')
    mounts = "".join(
        f"[[isolator.mounts]]\nxyz = [{x}, {y}, -0.15]\nstiffness = {k}\ndamping_ratio = 0.2\n"
        for (x, y), k in zip(CORNERS, UNEQUAL)
    )
    assert "stiffness = 1.5e5\ndamping_ratio = 0.2\n" in text
    text = text.replace("stiffness = 1.5e5\ndamping_ratio = 0.2\n", mounts)
    path = tmp_path / "rocking.toml"
    path.write_text(text)
    return path


def run_cli(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.slow
def test_cli_rms3d_symmetric(capsys, tmp_path):
    path = write_model(tmp_path)
    common = ["isolate", str(path), "--configs", "default,folded", "--objective", "rms3d"]
    common += ["--mounts", "symmetric", "--speed", str(SPEED), "--track-coherence", "0.2"]
    status, out, err = run_cli(capsys, *common, "--json", "--out", str(tmp_path))
    assert status == 0, err
    doc = json.loads(out)
    for key in (
        "stiffness", "damping", "damping_ratio", "static_sag_m", "objective", "value", "before",
        "after", "active_constraints", "mounts", "mount_stiffness", "rms_3d_m", "rms_ee_x_m",
    ):  # fmt: skip
        assert key in doc
    assert doc["objective"] == "rms3d" and doc["mounts"] == "symmetric"
    assert doc["mount_stiffness"] == [doc["stiffness"] / 4] * 4
    assert doc["static_sag_m"] <= 0.02 * (1 + 1e-12)
    for side in ("before", "after", "rigid"):
        r = doc[side]
        assert math.hypot(r["rms_ee_x_m"], r["rms_ee_y_m"], r["rms_ee_z_m"]) == pytest.approx(
            r["rms_3d_m"], rel=1e-12
        )
    assert doc["after"]["rms_3d_m"] == pytest.approx(doc["value"], rel=1e-12)
    assert doc["after"]["rms_3d_m"] < doc["before"]["rms_3d_m"]
    for name in ("isolate_bode.png", "isolate_tradeoff.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    # the same answer through the Python API
    d = design_isolator(
        load_model(str(path)), CONFIGS, objective="rms3d", psd=PSD, mounts="symmetric",
        track_coherence=0.2, tradeoff_points=0,
    )  # fmt: skip
    assert d.value == pytest.approx(doc["value"], rel=1e-9)
    status, out, err = run_cli(capsys, *common, "--no-plots")
    assert status == 0, err
    for needle in ("3-D RMS tool", "RMS ee_x travelling", "per mount (mean) stiffness",
                   "one stiffness and one damping each", "active constraints:"):  # fmt: skip
        assert needle in out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--objective", "rms3d"], "rms3d"),
        (["--mounts", "symmetric"], "symmetric"),
    ],
)
def test_cli_heave_model_exits_2_with_one_line(capsys, argv, needle):
    status, out, err = run_cli(capsys, "isolate", "--no-plots", *argv)
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--mounts", "equal"], "--mounts"),
        (["--objective", "rms4d"], "--objective"),
    ],
)
def test_cli_unknown_choice_exits_2_with_one_line(capsys, tmp_path, argv, needle):
    with pytest.raises(SystemExit) as exc:
        main(["isolate", str(write_model(tmp_path)), "--no-plots", *argv])
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err


def test_cli_bad_coherence_exits_2(capsys, tmp_path):
    path = write_model(tmp_path)
    argv = ["isolate", str(path), "--objective", "rms3d", "--track-coherence", "2", "--no-plots"]
    status, out, err = run_cli(capsys, *argv)
    assert status == 2 and out == "" and "--track-coherence" in err
    assert len(err.strip().splitlines()) == 1


def test_modal_and_solve_paths_agree(spec):
    """The per-node eigen-decomposition of K_b B (the fast path) equals the 3x3 solves."""
    p = IsolatorProblem(spec, CONFIGS, objective="rms3d", psd=PSD, mounts="symmetric")
    assert p._t_modal is not None
    for k, c in ((4e4, 300.0), (1.5e5, 2500.0), (3e6, 6e4)):
        modal = p.tool_responses(k, c)
        saved, p._t_modal = p._t_modal, None
        solved = p.tool_responses(k, c)
        p._t_modal = saved
        assert np.max(np.abs(modal - solved)) <= 1e-10 * np.max(np.abs(solved))


def test_isolator_added_to_rigid_rocking_wheels(spec):
    """--isolator-mass on rigid wheels of a rocking platform: one mount above each wheel."""
    d = design_isolator(
        spec.rigid(), ["default"], isolator_mass=30.0, objective="rms3d", psd=PSD,
        mounts="symmetric", tradeoff_points=0,
    )  # fmt: skip
    mounts = d.spec.isolator.mounts
    assert [m.xyz[:2] for m in mounts] == [w.xyz[:2] for w in spec.platform.wheels]
    assert d.before.label == "rigid wheels" and d.before.rms_3d_m == d.rigid.rms_3d_m
    assert d.verification() < 1e-9
