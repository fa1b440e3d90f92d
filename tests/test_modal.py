"""Modal analysis of records made from continuous-time truth (tests/modal_truth.py)."""

from __future__ import annotations

import modal_truth as mt
import numpy as np
import pytest
from scipy import signal

from platvib.apps.modal import analyse, estimate_frf
from platvib.apps.modal.stabilise import mac, mpc
from platvib.errors import ArgumentError, DataError

TRUTH = mt.make_truth()
FS = 200.0
BAND = (5.0, 70.0)


def test_truth_simulation_is_exact_against_lsim():
    rng = np.random.default_rng(1)
    h = 1 / 3200
    u = mt._force(3000, 1, 1 / h, 85, rng)
    a = mt.respond(TRUTH, u, h, (3,))
    A = mt._state_matrix(TRUTH.M, TRUTH.C, TRUTH.K)
    B = np.zeros((10, 1))
    B[5:, 0] = np.linalg.inv(TRUTH.M)[:, 3]
    _, y, _ = signal.lsim((A, B, A[5:], B[5:]), u[0], np.arange(3000) * h)
    assert np.abs(y.T - a).max() < 1e-9 * np.abs(a).max()


def test_h1_h2_hv_against_the_exact_frf():
    _, f, y = mt.simulate(TRUTH, duration=200, seed=5, snr_db=40)
    frf = estimate_frf(f, y, FS, nperseg=4000)
    w = 2 * np.pi * frf.frequency_hz
    Mi = np.linalg.inv(TRUTH.M)
    sel = (frf.frequency_hz > 5) & (frf.frequency_hz < 70)
    for k in np.flatnonzero(sel)[::50]:
        Z = -(w[k] ** 2) * TRUTH.M + 1j * w[k] * TRUTH.C + TRUTH.K
        exact = -(w[k] ** 2) * np.linalg.solve(Z, np.eye(5)[:, 3])
        # H1's random error: var(H) = (1 - g2) / (2 n g2) |H|^2 (Bendat & Piersol); 4 sigma
        g2 = frf.coherence[k]
        sigma = np.sqrt((1 - g2) / (2 * frf.n_averages * g2)) * np.abs(exact)
        assert np.all(np.abs(frf.H[k, :, 0] - exact) < 4 * sigma + 1e-3 * np.abs(exact))
    for est in ("H2", "Hv"):
        other = estimate_frf(f, y, FS, nperseg=4000, estimator=est)
        peak = np.argmax(np.abs(frf.H[sel, 0, 0]))
        assert abs(other.H[sel][peak, 0, 0] / frf.H[sel][peak, 0, 0] - 1) < 0.05
    assert Mi.shape == (5, 5)


def _check(result, tol_f, tol_z, mac_min):
    assert len(result.modes) == TRUTH.frequency_hz.size, [m.frequency_hz for m in result.modes]
    out = []
    for m, f0, z0, phi in zip(
        result.modes, TRUTH.frequency_hz, TRUTH.damping_ratio, TRUTH.shapes.T
    ):
        assert abs(m.frequency_hz / f0 - 1) < tol_f
        assert abs(m.damping_ratio / z0 - 1) < tol_z
        assert mac(m.shape, phi) >= mac_min
        assert m.frequency_std_hz < 0.005 * m.frequency_hz
        assert m.damping_ratio_std < 0.3 * m.damping_ratio
        out.append(
            (
                abs(m.frequency_hz - f0) / m.frequency_std_hz,
                abs(m.damping_ratio - z0) / m.damping_ratio_std,
            )
        )
    return np.array(out)


@pytest.mark.slow
def test_plscf_finds_every_mode_with_the_close_pair():
    _, f, y = mt.simulate(TRUTH, duration=300, seed=0)
    r = analyse(f, y, FS, BAND)
    assert r.method == "plscf"
    z = _check(r, 1e-3, 0.05, 0.99)
    assert np.all(z[:, 0] < 3)
    assert all(m.mpc > 0.95 for m in r.modes)


@pytest.mark.slow
def test_plscf_two_references():
    _, f, y = mt.simulate(TRUTH, duration=300, seed=2, inputs=(3, 0))
    r = analyse(f, y, FS, BAND, "plscf")
    _check(r, 1e-3, 0.05, 0.99)


@pytest.mark.slow
def test_ssi_cov_output_only():
    _, _, y = mt.simulate(TRUTH, duration=600, seed=0, inputs=(0, 1, 2, 3, 4))
    r = analyse(None, y, FS, BAND)
    assert r.method == "ssi-cov"
    z = _check(r, 2e-3, 0.10, 0.98)
    assert np.all(z < 3)


@pytest.mark.slow
def test_ssi_data_output_only():
    _, _, y = mt.simulate(TRUTH, duration=600, seed=1, inputs=(0, 1, 2, 3, 4))
    r = analyse(None, y, FS, BAND, "ssi-data")
    assert r.method == "ssi-data"
    z = _check(r, 2e-3, 0.10, 0.98)
    assert np.all(z < 3)


@pytest.mark.slow
def test_hammer_hits_double_hit_and_overload_rejected():
    _, f, y = mt.simulate_hammer(TRUTH, double_hit=3, overload=7, seed=0)
    r = analyse(f, y, 500.0, BAND, "hammer")
    assert r.method == "hammer"
    said = " ".join(r.warnings)
    assert "double hit" in said and "overload" in said
    z = _check(r, 1e-3, 0.05, 0.99)
    assert np.all(z < 3)


@pytest.mark.slow
def test_pure_noise_gives_no_mode_and_says_so():
    rng = np.random.default_rng(0)
    y = rng.standard_normal((4, 60000))
    for x in (None, rng.standard_normal((1, 60000))):
        r = analyse(x, y, FS, BAND)
        assert r.modes == []
        assert any("no mode is stable" in w for w in r.warnings)
    assert any("coherence" in w for w in r.warnings)


def test_mpc_and_mac_closed_form():
    assert mpc(np.array([1, -2, 0.5])) == pytest.approx(1.0)
    assert mpc(np.array([1, 1j])) == pytest.approx(0.0)
    assert mac(np.array([1, 2]), np.array([2j, 4j])) == pytest.approx(1.0)


def test_bad_arguments():
    y = np.random.default_rng(0).standard_normal((2, 1000))
    with pytest.raises(ArgumentError):
        analyse(None, y, FS, (5, 150))
    with pytest.raises(ArgumentError):
        analyse(None, y, FS, BAND, "plscf")
    with pytest.raises(DataError):
        analyse(None, y, FS, BAND)


def test_normal_blocks_equal_the_direct_products():
    from platvib.apps.modal.plscf import normal_blocks

    rng = np.random.default_rng(0)
    nf, no, ni, p = 40, 2, 2, 5
    w = np.linspace(1, 10, nf)
    H = rng.standard_normal((nf, no, ni)) + 1j * rng.standard_normal((nf, no, ni))
    W = rng.uniform(1, 2, (nf, no))
    R, S, T = normal_blocks(w, H, W, 0.2, p)
    z = np.exp(1j * np.outer(w * 0.2, np.arange(p + 1)))
    for o in range(no):
        X = W[:, o, None] * z
        Y = -(X[:, :, None] * H[:, o, None, :]).reshape(nf, (p + 1) * ni)
        np.testing.assert_allclose(R[o], (X.conj().T @ X).real, atol=1e-12)
        np.testing.assert_allclose(S[o], (X.conj().T @ Y).real, atol=1e-12)
        np.testing.assert_allclose(T[o], (Y.conj().T @ Y).real, atol=1e-11)


@pytest.mark.slow
def test_small_monte_carlo_sigma_covers_the_truth():
    """Three records, 15 estimates each of frequency and damping: a 3-sigma interval holds
    the truth 99.7 % of the time, so at most one miss in 15 is allowed (P(>1) < 1e-3); the
    larger Monte Carlo is scripts/bench_modal.py."""
    miss_f = miss_z = 0
    for seed in range(10, 13):
        _, f, y = mt.simulate(TRUTH, duration=300, seed=seed)
        z = _check(analyse(f, y, FS, BAND), 1e-3, 0.05, 0.99)
        miss_f += int(np.sum(z[:, 0] >= 3))
        miss_z += int(np.sum(z[:, 1] >= 3))
    assert miss_f <= 1 and miss_z <= 1


@pytest.mark.parametrize("weighting,twice", [("upc", False), ("cva", False), ("cva", True)])
def test_ssi_cov_exact_covariances_give_the_exact_poles(weighting, twice):
    """Closed form: the covariances of a known stochastic state space (R_0 from its Lyapunov
    equation plus white sensor noise, R_i = C A^(i-1) G) -> its poles, either weighting;
    ``twice``: a channel recorded twice without its own noise (CVA's weight is singular)."""
    from scipy import linalg

    from platvib.apps.modal.ssi import ssi_cov_orders

    fs, s = 100.0, 12
    lam = np.array([-0.3 + 2j * np.pi * 7, -0.5 + 2j * np.pi * 19])
    lam = np.r_[lam, lam.conj()]
    rng = np.random.default_rng(3)
    V = rng.standard_normal((4, 4)) + 1j * rng.standard_normal((4, 4))
    V = np.hstack([V[:, :2], V[:, :2].conj()])
    A = (V @ np.diag(np.exp(lam / fs)) @ np.linalg.inv(V)).real
    C = rng.standard_normal((3, 4))
    Sigma = linalg.solve_discrete_lyapunov(A, np.eye(4))
    G = A @ Sigma @ C.T
    R = np.empty((2 * s, 3, 3))
    R[0] = C @ Sigma @ C.T + 0.1 * np.eye(3)
    for i in range(1, 2 * s):
        R[i] = C @ np.linalg.matrix_power(A, i - 1) @ G
    if twice:
        R = R[:, [0, 1, 2, 0]][:, :, [0, 1, 2, 0]]
    ((_, got, _),) = ssi_cov_orders(R, fs, [4], s, weighting)
    got = np.sort_complex(got[got.imag > 0])
    np.testing.assert_allclose(got, np.sort_complex(lam[lam.imag > 0]), rtol=1e-8)


@pytest.mark.slow
def test_ssi_cov_small_monte_carlo_sigma_covers_the_truth():
    """Output only, three more records: every mode found, the sigmas small enough to use
    (0.5 % of f, 30 % of zeta) and at most one miss of 3 sigma in 15 (P(>1) < 1e-3)."""
    miss_f = miss_z = 0
    for seed in range(10, 13):
        _, _, y = mt.simulate(TRUTH, duration=600, seed=seed, inputs=(0, 1, 2, 3, 4))
        z = _check(analyse(None, y, FS, BAND), 1e-2, 0.5, 0.98)
        miss_f += int(np.sum(z[:, 0] >= 3))
        miss_z += int(np.sum(z[:, 1] >= 3))
    assert miss_f <= 1 and miss_z <= 1
