"""The estimators on records sampled from continuous-time truth (issue 13: no inverse crime).

The records here are made by methods the estimators do not use: the analytic response of
``m y'' + b y' + k y = f`` from rest to a multisine (a band-limited random force: many sines
of random frequency, amplitude and phase inside a band), and classical Runge-Kutta at a step
20 times finer than the sample interval for an analytic chirp or a force held constant over
each sample period (a DAC). Noise 1e-3 of the RMS position. The estimators discretise with
matrix exponentials of a held, linear or band-limited force; neither generator does.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from platvib.apps.estimation import estimate, estimate_record, frequency_fit
from platvib.apps.estimation.truth import (
    RATE,
    dac_force,
    linear_chirp,
    multisine_lines,
    multisine_record,
    rk4_record,
)
from platvib.cli import main
from platvib.errors import EstimationError


def test_the_two_generators_agree():
    """RK4 at 20x and the analytic response to the same multisine: 1e-7 of the RMS."""
    k, b, m = 4e4, 8.0, 1.0
    t, f, y = multisine_record(m, b, k, duration=1.0, lines=20, noise=0.0, seed=4)
    w, c = multisine_lines(np.random.default_rng(4), (1.0, 400.0), 20)

    def force(tt):
        return k * 1e-3 * (np.exp(1j * np.outer(tt, w)) @ c).real

    t2, f2, y2 = rk4_record(m, b, k, force, duration=1.0, noise=0.0)
    np.testing.assert_allclose(f2, f, rtol=0, atol=1e-9 * np.abs(f).max())
    assert np.max(np.abs(y2 - y)) < 1e-7 * np.sqrt(np.mean(y**2))


# ---------------------------------------------------------------- what must hold


def _write(tmp_path, t, f, y, name="d.csv"):
    path = tmp_path / name
    np.savetxt(
        path, np.column_stack([t, f, y]), delimiter=",", header="t,f,y", comments="", fmt="%.17g"
    )
    return str(path)


def _check(doc, k, b, m):
    for name, truth, tol in (("stiffness", k, 0.01), ("mass", m, 0.01), ("damping", b, 0.1)):
        v, s = doc[name], doc["std"][name]
        assert abs(v / truth - 1) < tol, (name, v, truth)
        assert abs(v - truth) < 3 * s, (name, v, truth, s)


CASES = {  # (m, b, k): the issue's table and the ends of its f_n range
    "chirp 0.032 fs to 0.25 fs": ((0.5, 2.0, 2e4), "chirp", 250.0),
    "chirp 0.16 fs to 0.4 fs": ((1.0, 20.0, 1e6), "chirp", 400.0),
    "random 0.0032 fs to 0.4 fs": ((2.0, 4.0, 800.0), "random", 400.0),
    "random f_n 0.5 Hz": ((12.0, 3.0, 12.0 * math.pi**2), "random", 40.0),
    "chirp f_n 160 Hz": ((4.0, 402.0, 4.0 * (2 * math.pi * 160) ** 2), "chirp", 400.0),
}


def _record(case, duration=6.0):
    (m, b, k), kind, top = CASES[case]
    fn = math.sqrt(k / m) / (2 * math.pi)
    lo = max(fn / 5, 0.1)
    if kind == "chirp":
        return rk4_record(m, b, k, linear_chirp(lo, top, duration, k * 1e-3), duration=duration)
    return multisine_record(m, b, k, band=(lo, top), duration=duration)


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.slow
def test_cli_estimate_json_on_continuous_truth(tmp_path, capsys, case):
    """``platvib estimate DATA.csv --json`` as a new user runs it: k, m 1 %, b 10 %, 3 sigma."""
    (m, b, k), _, _ = CASES[case]
    path = _write(tmp_path, *_record(case))
    assert main(["estimate", path, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == "frequency" and doc["hold"] == "band-limited"
    _check(doc, k, b, m)
    ekf = doc["methods"]["ekf"]  # the EKF beside it, band-limited hold: the same targets
    assert ekf["problem"] is None and ekf["std_widening"] == 1.0
    _check(ekf, k, b, m)


@pytest.mark.slow
def test_dac_held_force_zoh_and_auto(tmp_path, capsys):
    m, b, k = 12.0, 60.0, 1200.0
    t, f, y = rk4_record(m, b, k, dac_force(1.2, 3, 6.0), held=True)
    path = _write(tmp_path, t, f, y)
    for extra in (["--hold", "zoh"], []):
        assert main(["estimate", path, "--json", *extra]) == 0
        doc = json.loads(capsys.readouterr().out)
        assert doc["hold"] == "zoh"  # auto: the record's residuals choose the DAC model
        _check(doc, k, b, m)
    # the EKF with the exact held-force model agrees too
    ekf = estimate(t, f, y, hold="zoh").final
    _check(
        {"std": ekf.std, **{n: getattr(ekf, n) for n in ("stiffness", "mass", "damping")}}, k, b, m
    )


@pytest.mark.slow
def test_a_late_gap_gives_the_same_answer(tmp_path):
    """k 800, m 2, b 4, 10 s; 28 rows missing at t = 8.94 s."""
    m, b, k = 2.0, 4.0, 800.0
    t, f, y = multisine_record(m, b, k, duration=10.0, band=(0.2, 400.0), seed=5)
    keep = np.ones(t.size, dtype=bool)
    keep[8940 : 8940 + 28] = False
    full = estimate_record(t, f, y)
    gap = estimate_record(t[keep], f[keep], y[keep])
    assert any("gap" in w for w in gap.warnings)
    for rec in (full, gap):
        _check({"std": rec.std, **rec.values}, k, b, m)
    ekf = gap.ekf.final  # the EKF forgets the motion over the gap instead of guessing it
    assert gap.ekf.gaps == 1
    _check(
        {"std": ekf.std, **{n: getattr(ekf, n) for n in ("stiffness", "mass", "damping")}}, k, b, m
    )


@pytest.mark.slow
def test_ekf_widened_to_the_frequency_fit_when_its_hold_does_not_fit():
    """``--method ekf`` with the wrong intersample model (``foh`` on records excited to
    0.4 f_s): it refuses (its NIS check) or says so and widens its std to cover the
    frequency fit; it never reports a tight band around a wrong value."""
    for case in ("chirp 0.16 fs to 0.4 fs", "random 0.0032 fs to 0.4 fs", "chirp f_n 160 Hz"):
        (m, b, k), _, _ = CASES[case]
        t, f, y = _record(case)
        try:
            rec = estimate_record(t, f, y, method="ekf", hold="foh")
        except EstimationError:  # a refusal (NIS, too uncertain once re-opened): honest
            continue
        for name, truth in (("stiffness", k), ("mass", m)):
            z = abs(rec.values[name] - truth) / rec.std[name]
            assert z < 3, (case, name, z)
        assert rec.frequency.hold == "band-limited"  # the cross-check found its own hold


@pytest.mark.parametrize(
    "case, extra",
    [
        ("chirp 0.032 fs to 0.25 fs", ["--hold", "foh"]),  # was k -2.3 % at -45 sigma
        ("chirp f_n 160 Hz", ["--hold", "zoh"]),  # was k -26 % at -9 sigma
        ("chirp f_n 160 Hz", ["--method", "ekf", "--hold", "foh"]),  # was -74 % +- 74 %
    ],
)
@pytest.mark.slow
def test_a_forced_hold_the_record_rejects_is_refused_not_reported(tmp_path, capsys, case, extra):
    """The frequency fit refuses the user's hold on a record it fits with its own: the EKF
    under that hold is not reported alone instead (it was, tight and wrong), and an EKF
    widened past the relative-std limit by the cross-check is refused like any other."""
    path = _write(tmp_path, *_record(case))
    assert main(["estimate", path, "--json", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "hold" in err, err


@pytest.mark.slow
def test_frequency_fit_with_a_forced_hold_the_record_rejects_is_refused():
    """``--hold zoh`` on a band-limited chirp to 0.4 f_s (k 800, m 2, b 4): the zoh fit
    alone put the truth 3.8 sigma out (once widened to cover the band-limited fit's
    difference). Its residual follows the response (the structure test, issue 24 item 4),
    so the forced hold is refused, naming the hold the record fits; that hold answers."""
    from platvib.errors import HoldRejectedError

    k, b, m = 800.0, 4.0, 2.0
    t, f, y = rk4_record(m, b, k, linear_chirp(1.0, 400.0, 10.0, 0.8), duration=10.0, seed=1)
    with pytest.raises(HoldRejectedError, match="follows the response") as info:
        frequency_fit(t, f, y, hold="zoh")
    assert info.value.fits == "band-limited"
    fit = frequency_fit(t, f, y)
    assert fit.hold == "band-limited"
    for name, truth in (("stiffness", k), ("mass", m), ("damping", b)):
        assert abs(fit.values[name] - truth) < 3 * fit.std[name], name


@pytest.mark.slow
def test_frequency_fit_refuses_without_a_uniform_run():
    m, b, k = 1.0, 6.0, 1e4
    t, f, y = multisine_record(m, b, k, duration=2.0, band=(2.0, 200.0))
    rng = np.random.default_rng(1)
    tj = t + 2e-4 * rng.uniform(-1, 1, t.size) / RATE  # 0.02 % jitter of the time stamps
    with pytest.raises(Exception, match="uniformly sampled"):
        frequency_fit(tj, f, y)
    rec = estimate_record(tj, f, y)  # auto: the EKF alone, said so
    assert rec.method == "ekf" and any("EKF alone" in w for w in rec.warnings)
    _check({"std": rec.std, **rec.values}, k, b, m)
    # 20 % jitter of the stamps (the samples are still those of the uniform times): the
    # EKF's model no longer fits; it refuses or its band holds the truth, never tight+wrong
    tj = t + 0.2 * rng.uniform(-1, 1, t.size) / RATE
    try:
        rec = estimate_record(tj, f, y)
    except EstimationError:
        return
    for name, truth in (("stiffness", k), ("mass", m)):
        assert abs(rec.values[name] - truth) < 3 * rec.std[name]


def test_innovation_whiteness_check():
    """Batch means: white innovations leave the std alone; AR(1) ones (rho 0.5, long-run
    variance ratio (1 + rho)/(1 - rho) = 3) widen it by about sqrt(3)."""
    from scipy.signal import lfilter

    from platvib.apps.estimation.batch import innovation_correlation

    rng = np.random.default_rng(0)
    white = rng.standard_normal(400_000)  # the check reads the last quarter
    assert innovation_correlation(white)[1] == 1.0
    ar = lfilter([math.sqrt(1 - 0.25)], [1.0, -0.5], white)
    ratio, widen = innovation_correlation(ar)
    assert ratio == pytest.approx(3.0, rel=0.15) and widen == pytest.approx(math.sqrt(ratio))


def test_band_limited_reconstruction_moments():
    """The force reconstruction of the EKF's default hold: polynomials to degree 7 exactly,
    and the first two moments of a sinusoid over the interval (what the motion over a short
    step depends on most) to the documented accuracy, against their closed forms."""
    from platvib.apps.estimation.filter import HALF_WIDTH, reconstruction_weights

    W = reconstruction_weights()
    m = np.arange(1 - HALF_WIDTH, HALF_WIDTH + 1, dtype=float)
    for q in range(8):
        c = W @ m**q
        for j in range(4):
            moment = sum(c[i] / (i + j + 1) for i in range(4))
            assert moment == pytest.approx(1.0 / (j + q + 1), abs=1e-9)
    for top, tol in ((0.05, 1e-6), (0.35, 1e-5), (0.4, 5e-5)):
        for fr in np.linspace(0.0, top, 41):
            w = 2 * np.pi * fr
            c = W @ np.exp(1j * w * m)
            m0 = sum(c[i] / (i + 1) for i in range(4))
            m1 = sum(c[i] / (i + 2) for i in range(4))
            e0 = (np.exp(1j * w) - 1) / (1j * w) if w else 1.0
            e1 = (np.exp(1j * w) * (1 - 1j * w) - 1) / w**2 if w else 0.5
            assert abs(m0 - e0) < tol and abs(m1 - e1) < tol, (fr, abs(m0 - e0), abs(m1 - e1))


@pytest.mark.slow
def test_streaming_ekf_on_the_issue_chirp():
    """The streaming observer alone (no whole record to check against): chirp to 0.25 f_s
    at f_n = 0.032 f_s (it was -1.1 % at -5 sigma with a one-step quadratic force)."""
    from platvib.apps.estimation import StiffnessObserver

    (m, b, k), _, _ = CASES["chirp 0.032 fs to 0.25 fs"]
    t, f, y = _record("chirp 0.032 fs to 0.25 fs", duration=3.0)
    obs = StiffnessObserver()
    obs.step(f[0], y[0])
    for i in range(1, t.size):
        obs.step(f[i], y[i], t[i] - t[i - 1])
    est = obs.check()
    assert est.time == pytest.approx(t[-1 - obs.lookahead])
    _check(
        {"std": est.std, **{n: getattr(est, n) for n in ("stiffness", "mass", "damping")}}, k, b, m
    )


@pytest.mark.slow
def test_frequency_fit_band_test_and_uncertainty_at_their_nominal_rates():
    """On exactly modelled records (whole periods of a multisine on the DFT bins: no
    transient), the half-band test is chi-square with 3 dof and the sandwich does not widen
    the output-error least squares (the old jackknife over blocks of bins widened such
    records 10x, the old band test fired on correct ones). With the wrong hold the same
    test fires."""
    import platvib.apps.estimation.frequency as fr
    from platvib.apps.estimation.truth import periodic_record

    m, b, k = 2.0, 4.0, 800.0
    chi2s, z = [], []
    for seed in range(12):
        t, f, y = periodic_record(m, b, k, band=(0.637, 400.0), seed=seed)
        bins = fr._bins(t, f, y, fr.uniform_segments(t), 1.0 / RATE)
        chi2s.append(fr._band_split(bins, fr._fit(bins, "band-limited"))[0])
        ff = frequency_fit(t, f, y, hold="band-limited")
        assert not ff.warnings and max(ff.inflation) < 1.5, (seed, ff.inflation)
        z.append((ff.values["stiffness"] - k) / ff.std["stiffness"])
    assert max(chi2s) < 16.27 and 1.0 < np.mean(chi2s) < 5.5, chi2s  # mean 3 +- 0.7
    assert 0.5 < np.std(z) < 1.6, z
    t, f, y = _record("chirp 0.16 fs to 0.4 fs")
    try:
        ff = frequency_fit(t, f, y, hold="foh")
    except EstimationError as exc:  # the band test, or the residual's structure
        assert "does not follow the model with the foh hold" in str(exc) or (
            "fit (foh hold) follows the response" in str(exc)
        )
    else:
        assert any("halves of the excited band disagree" in w for w in ff.warnings)
