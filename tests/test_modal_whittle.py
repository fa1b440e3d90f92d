"""Whittle maximum-likelihood refinement of output-only modes (platvib.apps.modal.whittle)."""

from __future__ import annotations

import modal_truth as mt
import numpy as np
import pytest

from platvib.apps.modal import analyse, core
from platvib.apps.modal.stabilise import mac
from platvib.apps.modal.whittle import _averaged, _fit_group, _ll, _Model, refine_modes

TRUTH = mt.make_truth()
FS = 200.0
BAND = (5.0, 70.0)


def test_rank_two_score_and_information_equal_the_dense_ones():
    """The gradient and Fisher information built from the rank-2 forms of ``dS`` against
    the same sums over ``dS`` taken by central differences of the spectrum."""
    rng = np.random.default_rng(0)
    w = 2 * np.pi * np.linspace(20, 24, 30)
    fixed = rng.standard_normal((30, 4, 2)) + 1j * rng.standard_normal((30, 4, 2))
    model = _Model(w, 4, 2, [0, 2], [2.0, 3.0], fixed)
    th = rng.standard_normal(model.P) * 0.1
    th[0], th[1] = np.log(2 * np.pi * 22), np.log(0.015)
    k = 2 + 2 * 3
    th[k], th[k + 1] = np.log(2 * np.pi * 22.4), np.log(0.012)
    lnw, lnz, psi, Q = model.unpack(th)
    th = model.pack(lnw, lnz, psi, Q + 3 * np.eye(model.n))
    A = rng.standard_normal((30, 4, 6)) + 1j * rng.standard_normal((30, 4, 6))
    S_hat = A @ A.conj().transpose(0, 2, 1) / 6
    b = rng.uniform(1, 5, 30)
    S = model.spectrum(th)
    Si = np.linalg.inv(S)
    dS = []
    for p in range(model.P):
        h = 1e-6
        tp, tm = th.copy(), th.copy()
        tp[p] += h
        tm[p] -= h
        dS.append((model.spectrum(tp) - model.spectrum(tm)) / (2 * h))
    dS = np.array(dS)
    G = (Si - Si @ S_hat @ Si) * b[:, None, None]
    grad = -np.einsum("jab,pjba->p", G, dS).real
    W = Si[None] @ dS
    F = np.einsum("j,pjab,qjba->pq", b, W, W).real
    ll, g, info = model.score_information(th, S_hat, b)
    assert ll == pytest.approx(_ll(S, S_hat, b), rel=1e-12)
    assert np.abs(g - grad).max() < 1e-7 * np.abs(grad).max()
    assert np.abs(info - F).max() < 1e-7 * np.abs(F).max()


def test_block_means_of_a_curved_spectrum_are_corrected():
    """Noise-free block means of the truth's exact acceleration spectrum (white forces at
    every DOF, white sensor noise; the M, C, K chain, not the fit's model): with the
    curvature correction the fit lands on the truth (frequency within 2e-5, damping within
    1e-3); without it the damping ratios come out 0.3-0.7 % too high (the block means of a
    peak's convex tails look like a wider peak)."""
    fl = np.arange(0.5, 70, 1 / 600)
    w = 2 * np.pi * fl
    H = np.array(
        [-(x**2) * np.linalg.inv(-(x**2) * TRUTH.M + 1j * x * TRUTH.C + TRUTH.K) for x in w]
    )
    S = H @ H.conj().transpose(0, 2, 1) * 1e-4 + 1e-6 * np.eye(5)
    half = TRUTH.damping_ratio * TRUTH.frequency_hz
    wb, _, cnt, var = _averaged(fl, np.zeros((5, fl.size)), TRUTH.frequency_hz, half, 0.2)
    S_hat = np.zeros((cnt.size, 5, 5), complex)
    np.add.at(S_hat, np.repeat(np.arange(cnt.size), cnt.astype(int)), S)
    S_hat /= cnt[:, None, None]
    start = (TRUTH.frequency_hz * 1.001, TRUTH.damping_ratio * 1.05, TRUTH.shapes.T + 0j)
    none = (np.zeros(0), np.zeros(0), np.zeros((0, 5)))
    errors = []
    for v in (var, None):
        fits = _fit_group(wb, S_hat, cnt, *start, 30, none, v)
        assert all(r.ok for r in fits)
        errors.append(
            (
                np.abs([r.frequency_hz / f - 1 for r, f in zip(fits, TRUTH.frequency_hz)]),
                np.array([r.damping_ratio / z - 1 for r, z in zip(fits, TRUTH.damping_ratio)]),
            )
        )
    assert errors[0][0].max() < 2e-5
    assert np.abs(errors[0][1]).max() < 1e-3
    assert errors[1][1].min() > 2e-3


@pytest.mark.slow
def test_a_mode_below_the_band_is_fitted_as_a_nuisance_mode():
    """A 3 Hz mode under the 5-70 Hz band: SSI's diagram finds it, the Whittle fit (whose
    lines start at 0.5 Hz) models it, converges, and reports only the band's modes, within
    the output-only figures (without it in the model this record's fit fails and SSI's
    modes are kept)."""
    truth = mt.make_truth((3.0,) + mt.FREQS_HZ, (0.02,) + mt.ZETAS, seed=21)
    dofs = tuple(range(6))
    _, _, y = mt.simulate(truth, duration=600, seed=1, inputs=dofs, outputs=dofs)
    r = analyse(None, y, FS, BAND, "ssi-cov", refine=True)
    assert not r.warnings
    assert len(r.modes) == 5
    for m, f0, z0 in zip(r.modes, truth.frequency_hz[1:], truth.damping_ratio[1:]):
        assert abs(m.frequency_hz / f0 - 1) < 2e-3
        assert abs(m.damping_ratio / z0 - 1) < 0.10
        assert abs(m.frequency_hz - f0) < 3 * m.frequency_std_hz


@pytest.mark.slow
def test_refined_modes_within_the_targets_and_the_fisher_sigma_covers():
    """Two 600 s records (unmeasured forces at every DOF): the refined modes within the
    output-only figures (0.2 %, 10 %, MAC 0.98), and the truth within 3 of the refinement's
    own Fisher sigmas, at most one miss in the 20 (the Monte Carlo is
    scripts/bench_modal.py)."""
    misses = 0
    for seed in (20, 21):
        _, _, y = mt.simulate(TRUTH, duration=600, seed=seed, inputs=(0, 1, 2, 3, 4))
        ssi = analyse(None, y, FS, BAND, "ssi-cov", refine=False)
        modes = ssi.modes
        assert len(modes) == TRUTH.frequency_hz.size
        yc = y - y.mean(axis=1, keepdims=True)
        fits = refine_modes(
            yc,
            FS,
            BAND,
            [m.frequency_hz for m in modes],
            [m.damping_ratio for m in modes],
            [m.shape for m in modes],
            window_hz=(core.WINDOW_BELOW * BAND[0], BAND[1]),
        )
        for r, f0, z0, phi in zip(fits, TRUTH.frequency_hz, TRUTH.damping_ratio, TRUTH.shapes.T):
            assert r.ok
            assert abs(r.frequency_hz / f0 - 1) < 2e-3
            assert abs(r.damping_ratio / z0 - 1) < 0.10
            assert mac(r.shape, phi) >= 0.98
            assert r.frequency_std_hz < 0.005 * r.frequency_hz
            assert r.damping_ratio_std < 0.3 * r.damping_ratio
            misses += abs(r.frequency_hz - f0) >= 3 * r.frequency_std_hz
            misses += abs(r.damping_ratio - z0) >= 3 * r.damping_ratio_std
        refined = analyse(None, y, FS, BAND, "ssi-cov", refine=True)
        for m, r in zip(refined.modes, fits):
            assert m.frequency_hz == pytest.approx(r.frequency_hz, rel=1e-12)
            assert m.damping_ratio == pytest.approx(r.damping_ratio, rel=1e-12)
        # the reported sigmas stay the jackknife's
        assert [m.frequency_std_hz for m in refined.modes] == [m.frequency_std_hz for m in modes]
    assert misses <= 1


@pytest.mark.slow
def test_the_one_force_speed_record_is_refined():
    """120 s of 6 channels at 1 kHz, one force (a rank-one modal force covariance): the fit
    converges for every mode (it did not before its covariance was started by generalised
    least squares), within 3 jackknife sigma of SSI's estimate."""
    _, _, y = mt.speed_record(TRUTH)
    ssi = analyse(None, y, 1000.0, BAND, "ssi-cov", refine=False)
    refined = analyse(None, y, 1000.0, BAND, "ssi-cov", refine=True)
    assert len(refined.modes) == len(ssi.modes) == 5
    assert not refined.warnings
    for a, b in zip(ssi.modes, refined.modes):
        assert b.frequency_hz != a.frequency_hz
        assert abs(b.frequency_hz - a.frequency_hz) <= 3 * a.frequency_std_hz
        assert abs(b.damping_ratio - a.damping_ratio) <= 3 * a.damping_ratio_std
