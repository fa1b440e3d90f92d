"""isolate tells the truth: true peaks against a dense independent search, the ISO 2631-1 W_k
filter against the standard's table, acceleration objectives against direct integration, and
warnings on what a design makes worse."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from test_isolation import rocking_paper  # the built-in model rocking on four unequal mounts

from platvib.analysis.excitation import iso8608
from platvib.analysis.linear import linearize
from platvib.apps.isolation import (
    IsolatorProblem,
    design_isolator,
    format_table,
    wk_magnitude,
)
from platvib.cli import main
from platvib.model.spec import load_model

CONFIGS = ["default", "folded"]


@pytest.fixture(scope="module")
def paper():
    return load_model("paper")


def h_direct(lin, output: str, freq_hz) -> np.ndarray:
    """|output / ground| of a linear model by its own matrices, one solve per frequency."""
    rows, direct = lin.output_map([output])
    w = 2.0 * math.pi * np.atleast_1d(np.asarray(freq_hz, dtype=float))
    dyn = lin.K[None] + 1j * w[:, None, None] * lin.C[None] - (w * w)[:, None, None] * lin.M[None]
    rhs = lin.b_k[None] + 1j * w[:, None] * lin.b_c[None] - (w * w)[:, None] * lin.b_m[None]
    x = np.linalg.solve(dyn, rhs[..., None])[..., 0]
    return np.abs(x @ rows[0] + direct[0])


def dense_peak(lin, output: str, fmin: float, fmax: float) -> tuple[float, float]:
    """Brute force on 20,001 log points, then a bounded scalar search around the largest."""
    f = np.geomspace(fmin, fmax, 20001)
    h = h_direct(lin, output, f)
    i = int(np.argmax(h))
    lo, hi = f[max(i - 1, 0)], f[min(i + 1, f.size - 1)]
    res = minimize_scalar(
        lambda x: -float(h_direct(lin, output, x)[0]),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-10 * f[i]},
    )
    if -res.fun > h[i]:
        return float(-res.fun), float(res.x)
    return float(h[i]), float(f[i])


# --------------------------------------------------------------------------- true peaks


@pytest.mark.parametrize("rocking", [False, True])
@pytest.mark.slow
def test_true_peak_matches_a_dense_independent_search(paper, rocking):
    """On a coarse grid (the paper's 1 Hz steps) the fast path's refined peak equals a dense
    brute-force search of a fresh linearisation to 0.1 %, where the grid reads low."""
    spec = rocking_paper() if rocking else paper
    grid = np.linspace(1.0, 100.0, 100)
    problem = IsolatorProblem(spec, CONFIGS, frequency_hz=grid)
    low_by = []
    for k, zeta in ((1.31e5, 0.05), (4.0e5, 0.3), (3.0e4, 1.0)):
        c = problem.damping(k, zeta)
        found = problem.true_peaks(k, c)
        grid_max = np.abs(problem.response(k, c)).max(axis=1)
        for i, q in enumerate(problem.qs):
            lin = linearize(spec.with_isolator(stiffness=k, damping=c), q)
            value, at = dense_peak(lin, "ee_z", 1.0, 100.0)
            assert found.value[i] == pytest.approx(value, rel=1e-3)
            assert found.frequency_hz[i] == pytest.approx(at, rel=1e-3)
            assert not found.at_band_edge[i]
            low_by.append(1.0 - grid_max[i] / value)
    assert max(low_by) > 0.01  # the grid alone would have been wrong by more than 1 %


def test_band_edge_maximum_is_flagged(paper):
    """Over 1-3 Hz the response still rises at 3 Hz: the maximum is the band edge."""
    problem = IsolatorProblem(paper, ["default"], frequency_hz=np.geomspace(1.0, 3.0, 40))
    k, c = 1.5e5, problem.damping(1.5e5, 0.2)
    found = problem.true_peaks(k, c)
    lin = linearize(paper.with_isolator(stiffness=k, damping=c), paper.configuration("default"))
    assert found.at_band_edge[0] and found.frequency_hz[0] == pytest.approx(3.0, rel=1e-12)
    assert found.value[0] == pytest.approx(h_direct(lin, "ee_z", 3.0)[0], rel=1e-9)
    d = design_isolator(
        paper, ["default"], frequency_hz=np.geomspace(1.0, 3.0, 40), band_hz=(1.0, 3.0),
        tradeoff_points=0,
    )  # fmt: skip
    assert d.before.peak_at_band_edge and "band edge 3 Hz" in format_table(d)


@pytest.mark.slow
def test_report_peaks_are_true_peaks(paper):
    """Rigid, current and recommended peaks of the report (fast and direct paths) equal the
    dense search, and the drawn curves of the Bode figure reach them."""
    d = design_isolator(paper, ["default"], tradeoff_points=0)
    q = paper.configuration("default")
    for report, spec in ((d.rigid, paper.rigid()), (d.before, paper), (d.after, d.spec)):
        lin = linearize(spec, q)
        value, _ = dense_peak(lin, "ee_z", 1.0, 100.0)
        assert report.peak_transmissibility == pytest.approx(value, rel=1e-6)
        # (the minimax answer has two equal peaks: check the value at the reported frequency)
        at = h_direct(lin, "ee_z", report.peak_frequency_hz)[0]
        assert at == pytest.approx(value, rel=1e-6)
    drawn = [r.magnitude(0).max() for r in d.responses()]
    wanted = [d.rigid, d.before, d.after]
    for got, rep in zip(drawn, wanted):
        assert got == pytest.approx(rep.peak_transmissibility, rel=1e-9)


# --------------------------------------------------------------------------- W_k


def test_wk_filter_against_the_standard_table():
    """ISO 2631-1:1997 Table 3, W_k factors (x 1000), given to three digits."""
    table = {
        0.5: 418,
        1.0: 482,
        2.0: 531,
        4.0: 967,
        6.3: 1054,
        8.0: 1036,
        12.5: 902,
        16.0: 768,
        31.5: 405,
        50.0: 246,
        100.0: 88.7,
    }
    freq = np.array(list(table))
    expected = np.array(list(table.values())) / 1000.0
    assert np.allclose(wk_magnitude(freq), expected, rtol=5e-3, atol=0)


def test_acceleration_objectives_against_direct_integration(paper):
    """acc and wk values equal a trapezoid integration of |H|^2 omega^4 (|W_k|^2) S on a
    dense grid, from a fresh linearisation of the answer."""
    psd = iso8608("C", 1.0)
    f = np.geomspace(1.0, 100.0, 40001)
    w = 2 * math.pi * f
    for objective, weight in (("acc", np.ones_like(f)), ("wk", wk_magnitude(f) ** 2)):
        d = design_isolator(paper, ["default"], objective=objective, psd=psd, tradeoff_points=0)
        h = h_direct(linearize(d.spec, paper.configuration("default")), "ee_z", f)
        direct = math.sqrt(np.trapezoid(h**2 * w**4 * weight * psd(f), f))
        assert d.value == pytest.approx(direct, rel=1e-4)
        metric = "rms_acceleration_m_s2" if objective == "acc" else "wk_acceleration_m_s2"
        assert getattr(d.after, metric) == pytest.approx(d.value, rel=1e-12)
    # minimising acceleration does not make acceleration worse than minimising displacement
    rms = design_isolator(paper, ["default"], objective="rms", psd=psd, tradeoff_points=0)
    acc = design_isolator(paper, ["default"], objective="acc", psd=psd, tradeoff_points=0)
    assert acc.after.rms_acceleration_m_s2 <= rms.after.rms_acceleration_m_s2


# --------------------------------------------------------------------------- warnings


def run_cli(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_worsened_metric_warning_fires_on_the_rms_example(capsys):
    """The issue's example: --objective rms lowers RMS displacement but raises the tool's
    acceleration by far more than 20 %: one stderr line and the JSON warnings say so."""
    status, out, err = run_cli(capsys, "isolate", "--objective", "rms", "--no-plots", "--json")
    assert status == 0, err
    doc = json.loads(out)
    b, a = doc["before"], doc["after"]
    assert a["rms_displacement_m"] < b["rms_displacement_m"]
    assert a["rms_acceleration_m_s2"] > 1.2 * b["rms_acceleration_m_s2"]
    assert len(doc["warnings"]) == 1 and "RMS ee_z acceleration" in doc["warnings"][0]
    lines = [line for line in err.splitlines() if "warning:" in line]
    assert len(lines) == 1 and "acceleration +" in lines[0]
    assert any("sag limit binds" in note for note in doc["active_bounds"])
    status, out, err = run_cli(capsys, "isolate", "--objective", "rms", "--no-plots")
    for label in ("peak |ee_z/ground|", "RMS ee_z displacement", "RMS ee_z acceleration",
                  "W_k-weighted", "static sag"):  # fmt: skip
        assert label in out


@pytest.mark.slow
def test_no_warning_when_nothing_worsens_by_20_percent(capsys):
    """The default peak design: no metric 20 % worse than the current isolator."""
    status, out, err = run_cli(capsys, "isolate", "--no-plots", "--json")
    assert status == 0, err
    doc = json.loads(out)
    b, a = doc["before"], doc["after"]
    for key in ("peak_transmissibility", "rms_displacement_m", "rms_acceleration_m_s2",
                "wk_acceleration_m_s2", "static_sag_m"):  # fmt: skip
        assert a[key] <= 1.2 * b[key]
    assert doc["warnings"] == [] and "warning" not in err


def test_damping_bound_is_said(paper):
    """A damping ratio held at --zeta-max is said in words and warned about."""
    from platvib.apps.isolation import SearchBounds

    d = design_isolator(
        paper, ["default"], objective="rms", bounds=SearchBounds(zeta_max=0.3), tradeoff_points=0
    )
    assert "damping_ratio_max" in d.active_constraints
    assert any("zeta_max 0.3" in w for w in d.warnings)
    assert "upper bound zeta_max 0.3" in format_table(d)


def test_progress_lines_after_two_seconds():
    """The command's progress reporter writes a line per few seconds, none in a short run."""
    from platvib.cli.isolate import _Progress

    stream = io.StringIO()
    bar = _Progress(True, stream)
    bar("search", 10, None)
    assert stream.getvalue() == ""
    bar.start -= 10.0
    bar._last -= 10.0
    bar("linearise", 40, 100)
    bar("linearise", 41, 100)  # within `every` seconds of the last: silent
    assert stream.getvalue().splitlines() == ["isolate: 40/100 configurations linearised (10 s)"]
    quiet = io.StringIO()
    off = _Progress(False, quiet)
    off.start -= 10.0
    off("search", 5, None)
    assert quiet.getvalue() == ""
