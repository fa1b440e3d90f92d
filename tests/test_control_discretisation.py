"""The discretisations and the closed loop of apps/control are the libraries' (scipy,
python-control): checked here against closed forms and the libraries independently."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from platvib.apps.control.runner import tustin


def _tf(a, b, c, d, x):
    """Transfer matrix ``C (x I - A)^-1 B + D`` at the complex point ``x``."""
    return c @ np.linalg.solve(x * np.eye(a.shape[0]) - a, b) + d


def test_tustin_of_a_first_order_lag_is_the_bilinear_closed_form():
    """``u = xc``, ``xc' = -a xc + y`` (``1/(s + a)``): Tustin's rule gives
    ``Ad = (2 - a h)/(2 + a h)``, ``Bd = 2 h/(2 + a h)``, ``Cd = 2/(2 + a h)``,
    ``Dd = h/(2 + a h)``."""
    a, h = 37.0, 2e-3
    ctrl = SimpleNamespace(
        A=np.array([[-a]]), B=np.array([[1.0]]), C=np.array([[1.0]]), D=np.array([[0.0]])
    )
    ad, bd, cd, dd = (float(np.squeeze(v)) for v in tustin(ctrl, h))
    den = 2.0 + a * h
    assert math.isclose(ad, (2.0 - a * h) / den, rel_tol=1e-14)
    assert math.isclose(bd, 2.0 * h / den, rel_tol=1e-14)
    assert math.isclose(cd, 2.0 / den, rel_tol=1e-14)
    assert math.isclose(dd, h / den, rel_tol=1e-14)


def test_tustin_maps_the_transfer_matrix_through_the_bilinear_substitution():
    """``H_d(z) = H_c(2/h (z - 1)/(z + 1))`` on the unit circle, for a random 6-state MIMO
    controller (the defining property, whatever the realisation)."""
    rng = np.random.default_rng(7)
    k, p, m, h = 6, 3, 2, 1e-3
    a = rng.normal(size=(k, k)) * 200.0 - 300.0 * np.eye(k)
    ctrl = SimpleNamespace(
        A=a, B=rng.normal(size=(k, p)), C=rng.normal(size=(m, k)), D=rng.normal(size=(m, p))
    )
    ad, bd, cd, dd = tustin(ctrl, h)
    for theta in (0.01, 0.3, 1.0, 2.5):
        z = np.exp(1j * theta)
        s = 2.0 / h * (z - 1.0) / (z + 1.0)
        ref = _tf(ctrl.A, ctrl.B, ctrl.C, ctrl.D, s)
        got = _tf(ad, bd, cd, dd, z)
        assert np.abs(got - ref).max() < 1e-12 * np.abs(ref).max(), theta


def test_tustin_of_a_static_gain_is_the_gain():
    ctrl = SimpleNamespace(
        A=np.zeros((0, 0)), B=np.zeros((0, 2)), C=np.zeros((1, 0)), D=np.array([[3.0, -1.0]])
    )
    ad, bd, cd, dd = tustin(ctrl, 1e-3)
    assert ad.shape == (0, 0) and np.array_equal(dd, ctrl.D)


def test_zero_order_hold_of_an_undamped_oscillator_is_the_closed_form():
    """``x'' = -w^2 x + u`` held over ``h``: ``Gamma = ((1 - cos wh)/w^2, sin(wh)/w)``,
    ``Phi`` the rotation; the ground noise covariance by Van Loan beside it."""
    from platvib.apps.control.runner import sampled_plant

    w, h = 2.0 * math.pi * 40.0, 1e-3
    a = np.array([[0.0, 1.0], [-(w**2), 0.0]])
    shaped = SimpleNamespace(
        A=a,
        B_u=np.array([[0.0], [1.0]]),
        B_w=np.array([[0.0], [1.0]]),
        velocity_psd=2.0,
        core=SimpleNamespace(m=1),
    )
    phi, gam, qd = sampled_plant(shaped, h)
    c, s = math.cos(w * h), math.sin(w * h)
    np.testing.assert_allclose(phi, [[c, s / w], [-w * s, c]], rtol=0, atol=1e-13 * w)
    np.testing.assert_allclose(gam[:, 0], [(1.0 - c) / w**2, s / w], rtol=1e-12)
    # Q = int_0^h (sin(wt)/w, cos(wt))^T (...) dt, unit intensity
    q11 = (h / 2.0 - math.sin(2 * w * h) / (4 * w)) / w**2
    q12 = math.sin(w * h) ** 2 / (2 * w**2)
    q22 = h / 2.0 + math.sin(2 * w * h) / (4 * w)
    np.testing.assert_allclose(qd, [[q11, q12], [q12, q22]], rtol=1e-10)


@pytest.fixture(scope="module")
def paper_shaped():
    from platvib.analysis.excitation import iso8608
    from platvib.analysis.linear import linearize
    from platvib.apps.control import ActivePlant
    from platvib.model.spec import load_model

    return ActivePlant.from_linear(linearize(load_model("paper"))).shaped(iso8608("C", 1.0))


def test_close_loop_is_python_controls_positive_feedback_on_the_built_in_model(paper_shaped):
    """The loop of the LQG on the paper model: A and B as ``control.feedback(P, K, +1)``
    with the plant's inputs ``(u, w, sensor noise)`` and outputs the controller's."""
    import control

    from platvib.apps.control import Weights, lqg
    from platvib.apps.control.evaluate import _signal_rows, shaped_loop

    shaped = paper_shaped
    ctrl = lqg(shaped, Weights(force=1.0))
    loop = shaped_loop(shaped, ctrl)
    cy, dy, ey = _signal_rows(shaped)(list(ctrl.inputs))
    nz, m, p, k = shaped.A.shape[0], shaped.B_u.shape[1], len(ctrl.inputs), ctrl.A.shape[0]
    plant = control.ss(
        shaped.A,
        np.hstack([shaped.B_u, shaped.B_w, np.zeros((nz, p))]),
        cy,
        np.hstack([dy, ey, np.eye(p)]),
    )
    pad = (np.zeros((1 + p, k)), np.zeros((1 + p, p)))
    kss = control.ss(ctrl.A, ctrl.B, np.vstack([ctrl.C, pad[0]]), np.vstack([ctrl.D, pad[1]]))
    ref = control.feedback(plant, kss, sign=1)
    assert np.abs(ref.A - loop.A).max() <= 1e-12 * np.abs(loop.A).max()
    assert np.abs(ref.B[:, m:] - loop.B).max() <= 1e-12 * np.abs(loop.B).max()


def test_floor_filter_is_scipys_butterworth_band_over_s():
    """``x/w = W(s)/s``: scipy's analog 2nd-order Butterworth low-pass at ``f_hi`` times its
    high-pass at ``f_lo``, over ``s``; the rows are ``(x, x', x'')`` (times ``s``, ``s^2``)."""
    from scipy.signal import butter, freqs

    from platvib.apps.control.plant import floor_filter

    lo, hi = 1.5, 80.0
    a, b, e = floor_filter((lo, hi))
    f = np.geomspace(0.05, 2e3, 41)
    s = 2j * np.pi * f
    low = freqs(*butter(2, 2 * np.pi * hi, "low", analog=True), worN=2 * np.pi * f)[1]
    high = freqs(*butter(2, 2 * np.pi * lo, "high", analog=True), worN=2 * np.pi * f)[1]
    ref = low * high / s
    for power, row in enumerate(e):
        got = np.array([row @ np.linalg.solve(si * np.eye(4) - a, b[:, 0]) for si in s])
        want = ref * s**power  # to 1e-12 of the peak (the tails are rounding of the solve)
        assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max(), power


def test_wk_band_limiting_is_scipys_butterworth():
    """ISO 2631-1's band limiting (Q = 1/sqrt 2 at 0.4 and 100 Hz) is scipy's analog
    2nd-order Butterworth pair: W_k divided by it is the transition times the step."""
    from scipy.signal import butter, freqs

    from platvib.apps.isolation.weighting import WK_PARAMETERS as P
    from platvib.apps.isolation.weighting import wk_response

    f = np.geomspace(0.01, 1e3, 57)
    w = 2 * np.pi * f
    low = freqs(*butter(2, 2 * np.pi * P["f2"], "low", analog=True), worN=w)[1]
    high = freqs(*butter(2, 2 * np.pi * P["f1"], "high", analog=True), worN=w)[1]
    s = 1j * w
    w3, w4, w5, w6 = (2 * np.pi * P[k] for k in ("f3", "f4", "f5", "f6"))
    rest = (1 + s / w3) / (1 + s / (P["q4"] * w4) + (s / w4) ** 2)
    rest *= (s * s + w5 * s / P["q5"] + w5**2) / (s * s + w6 * s / P["q6"] + w6**2)
    np.testing.assert_allclose(wk_response(f), low * high * rest, rtol=1e-12)


def test_simulated_loops_command_hold_is_scipys_zero_order_hold(paper_shaped):
    """The sampled simulation's plant step (the simulator's phi functions) holds the command
    as scipy's ``cont2discrete(..., "zoh")`` does: ``Phi`` and ``Gamma`` of the core plant."""
    from scipy.signal import cont2discrete

    from platvib.apps.control.runner import Loop

    core, h = paper_shaped.core, 1e-3
    loop = Loop(paper_shaped, h, linear=True)
    no_out = (np.zeros((0, core.states)), np.zeros((0, core.m)))
    phi, gam = cont2discrete((core.A, core.B_u, *no_out), h, method="zoh")[:2]
    assert np.abs(loop.phi0 - phi).max() <= 1e-12 * np.abs(phi).max()
    assert np.abs(loop.gamma - gam).max() <= 1e-12 * np.abs(gam).max()
