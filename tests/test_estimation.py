"""The stiffness observer (issue 6): discretisation, internal consistency, failures, CLI.

The records of this module come from :func:`platvib.apps.estimation.simulate`, which is exact
for a force linear between its samples: they test the filter against its own model
(``hold="foh"``, the matched assumption) and the refusals. Accuracy on records sampled from
continuous-time truth (no inverse crime) is tested in ``test_estimation_truth.py``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.stats import chi2

from platvib.apps.estimation import (
    ImpedanceEKF,
    LeanEKF,
    StiffnessObserver,
    check_data,
    chirp,
    derived,
    estimate,
    joint_estimate,
    joint_response,
    load_csv,
    one_dof_fit,
    simulate,
    simulate_response,
)
from platvib.apps.estimation.filter import _Propagator
from platvib.apps.estimation.warmup import _arx_fit, _integral_fit
from platvib.cli import main
from platvib.errors import DataError, EstimationError

# ---------------------------------------------------------------- discretisation (closed form)


def _exact_step(x, f0, f1, dtau, e2=0.0, e3=0.0):
    """Exact map by scipy's expm of the 6 x 6 system (y, v and f with three derivatives)
    for the force ``f0 + (f1 - f0) u + e2 (u^2 - u) + e3 (u^3 - u)``, ``u = tau / dtau``."""
    a, c, g = x[2:]
    A = np.zeros((6, 6))
    A[0, 1], A[1, 0], A[1, 1], A[1, 2], A[2, 3], A[3, 4], A[4, 5] = 1.0, a, c, g, 1.0, 1.0, 1.0
    p = np.polynomial.Polynomial([f0, f1 - f0 - e2 - e3, e2, e3])  # in u
    d = [p.deriv(j)(0.0) / dtau**j for j in range(4)]
    w = expm(A * dtau) @ np.array([x[0], x[1], *d])
    return w[:2]


@pytest.mark.parametrize("dtau", [1e-3, 0.05, 0.5, 1.0, 3.0])
def test_propagator_is_the_exact_map_and_its_jacobian(dtau):
    rng = np.random.default_rng(7)
    prop = _Propagator()
    for _ in range(10):
        x = np.array(
            [
                rng.normal(),
                rng.normal(),
                -rng.uniform(0.2, 3),
                -rng.uniform(0, 0.5),
                rng.uniform(0.2, 3),
            ]
        )
        f0, f1, e2, e3 = rng.normal(size=4)
        xn, F = prop(x, f0, f1, dtau)
        np.testing.assert_allclose(xn[:2], _exact_step(x, f0, f1, dtau), rtol=0, atol=1e-10)
        xc, _ = prop(x, f0, f1, dtau, e2, e3)  # a cubic force over the step (its derivative
        # states, up to 6 e3 / dtau^3, set the series' truncation: 1e-9 of the unit state)
        np.testing.assert_allclose(xc[:2], _exact_step(x, f0, f1, dtau, e2, e3), rtol=0, atol=1e-9)
        np.testing.assert_array_equal(xn[2:], x[2:])
        J = np.zeros((2, 5))
        for j in range(5):
            e = 1e-6
            xp, xm = x.copy(), x.copy()
            xp[j] += e
            xm[j] -= e
            J[:, j] = (_exact_step(xp, f0, f1, dtau) - _exact_step(xm, f0, f1, dtau)) / (2 * e)
        np.testing.assert_allclose(F[:2], J, rtol=0, atol=1e-7)
        np.testing.assert_array_equal(F[2:], np.eye(5)[2:])


def test_derived_values_and_delta_method():
    k, b, m = 2.0e4, 12.0, 1.5
    theta = np.array([-k / m, -b / m, 1 / m])
    rng = np.random.default_rng(3)
    L = rng.normal(size=(3, 3)) * np.array([10.0, 0.1, 1e-3])
    cov = L @ L.T * 1e-6
    values, std = derived(theta, cov)
    assert values["stiffness"] == pytest.approx(k, rel=1e-14)
    assert values["damping"] == pytest.approx(b, rel=1e-14)
    assert values["mass"] == pytest.approx(m, rel=1e-14)
    assert values["natural_frequency_hz"] == pytest.approx(math.sqrt(k / m) / (2 * math.pi))
    assert values["damping_ratio"] == pytest.approx(b / (2 * math.sqrt(k * m)))
    for name in values:  # delta method = J P J^T with a finite-difference J
        J = np.zeros(3)
        for j in range(3):
            e = 1e-6 * abs(theta[j])
            tp, tm = theta.copy(), theta.copy()
            tp[j] += e
            tm[j] -= e
            J[j] = (derived(tp, cov)[0][name] - derived(tm, cov)[0][name]) / (2 * e)
        assert std[name] == pytest.approx(math.sqrt(J @ cov @ J), rel=1e-6)


def test_lean_filter_equals_filterpy_filter():
    rng = np.random.default_rng(5)
    x0 = np.array([0.1, 0.0, -1.2, -0.1, 0.9])
    P0 = np.diag([1e-4, 1.0, 0.1, 0.01, 0.1])
    lean = LeanEKF(x0, P0, 1e-4, q_drift=1e-6, q_force=1e-6)
    ref = ImpedanceEKF(x0, P0, 1e-4, q_drift=1e-6, q_force=1e-6)
    f_prev = 0.0
    for i in range(400):
        f = math.sin(0.05 * i + 0.001 * i * i)
        z = 0.3 * math.sin(0.05 * i) + 1e-2 * rng.normal()
        dtau = 0.05 * (1 + 0.5 * rng.random())  # non-uniform steps
        a = lean.step(f_prev, f, dtau, 1e-3, z)
        b = ref.step(f_prev, f, dtau, 1e-3, z)
        f_prev = f
        assert a == pytest.approx(b, rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(lean.x, ref.x.ravel(), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(lean.P, ref.P, rtol=1e-9, atol=1e-12 * np.abs(ref.P).max())


@pytest.mark.slow
def test_batch_backends_agree():
    d = simulate(mass=1.0, stiffness=1e4, duration=1.0, seed=2)
    a = estimate(d.time, d.force, d.position, backend="lean", hold="foh")
    b = estimate(d.time, d.force, d.position, backend="filterpy", hold="foh")
    np.testing.assert_allclose(a.parameters, b.parameters, rtol=1e-9)
    np.testing.assert_allclose(
        a.covariance, b.covariance, rtol=1e-9, atol=1e-9 * np.abs(b.covariance).max()
    )


# ---------------------------------------------------------------- warm-up


def test_warmup_fits_are_exact_without_noise():
    # fine sampling: the integral form; coarse sampling: the exact discrete model
    k, b, m = 400.0, 2.0, 4.0  # f_n 1.6 Hz at 1 kHz
    d = simulate(mass=m, damping=b, stiffness=k, duration=3.0, noise=0.0)
    w = _integral_fit(d.time, d.force, d.position)
    assert (w.stiffness, w.damping, w.mass) == pytest.approx((k, b, m), rel=2e-3)
    k, b, m = 4.0e6, 200.0, 4.0  # f_n 160 Hz at 1 kHz
    d = simulate(mass=m, damping=b, stiffness=k, duration=0.5, noise=0.0)
    w = _arx_fit(d.time, d.force, d.position)
    assert (w.stiffness, w.damping, w.mass) == pytest.approx((k, b, m), rel=1e-6)


# ---------------------------------------------------------------- what must hold


@pytest.mark.parametrize("k_over_m", [10.0, 1e2, 1e3, 1e4, 1e5, 1e6])
@pytest.mark.slow
def test_chirp_accuracy_over_k_over_m(k_over_m):
    """Chirp, 1 kHz, 10 s, noise 1e-3 of RMS: k, m within 1 %, b within 10 %, 3 sigma covers."""
    mass = 2.5
    d = simulate(
        mass=mass, stiffness=k_over_m * mass, duration=10.0, rate_hz=1000.0, noise=1e-3, seed=11
    )
    result = estimate(d.time, d.force, d.position, hold="foh")
    est = result.final
    truth = d.truth()
    late = d.time >= 5.0  # the bands cover the truth over the whole second half too
    for name in ("stiffness", "damping", "mass"):
        z = (result.values[name][late] - truth[name]) / result.std[name][late]
        assert np.mean(np.abs(z) < 3) > 0.99, name
    assert est.stiffness == pytest.approx(truth["stiffness"], rel=0.01)
    assert est.mass == pytest.approx(truth["mass"], rel=0.01)
    assert est.damping == pytest.approx(truth["damping"], rel=0.10)
    for name in ("stiffness", "damping", "mass", "natural_frequency_hz", "damping_ratio"):
        assert abs(getattr(est, name) - truth[name]) < 3 * est.std[name], name


@pytest.mark.parametrize("k_over_m", [1e2, 1e5])
@pytest.mark.slow
def test_force_noise_untold(k_over_m):
    """Noise 1e-3 of RMS on the force as well (the filter is not told): still within 1 %."""
    d = simulate(mass=1.0, stiffness=k_over_m, duration=10.0, noise=1e-3, force_noise=1e-3, seed=12)
    est = estimate(d.time, d.force, d.position, hold="foh").final
    truth = d.truth()
    for name, tol in (("stiffness", 0.01), ("mass", 0.01), ("damping", 0.1)):
        assert getattr(est, name) == pytest.approx(truth[name], rel=tol)
        assert abs(getattr(est, name) - truth[name]) < 3 * est.std[name]


def test_streaming_without_excitation_stays_in_warm_up():
    obs = StiffnessObserver(warmup=64, warmup_max=256)
    rng = np.random.default_rng(0)
    assert obs.step(0.0, 0.0) is None
    for _ in range(1000):
        assert obs.step(0.0, 1e-6 * rng.standard_normal(), 1e-3) is None
    assert not obs.ready and "no excitation" in obs.status
    assert len(obs._buf_t) <= 256
    with pytest.raises(EstimationError, match="no excitation"):
        obs.estimate()


@pytest.mark.slow
def test_nees_over_100_monte_carlo_runs():
    """Mean NEES of the parameter states within the 95 % chi-square bounds.

    100 runs of 1.5 s at 1 kHz under a random force (k/m = 1e4 s^-2), default noise
    estimation, no drift (the truth is constant, so that is the matched model).
    """
    runs = 100
    nees = []
    for seed in range(runs):
        d = simulate(mass=1.0, stiffness=1e4, duration=1.5, excitation="random", seed=1000 + seed)
        r = estimate(
            d.time, d.force, d.position, drift=0.0, hold="foh"
        )  # constant truth: matched model
        nees.append(r.nees(d.mass, d.damping, d.stiffness[-1]))
    lo, hi = chi2.ppf([0.025, 0.975], 3 * runs) / runs
    assert lo < np.mean(nees) < hi


@pytest.mark.slow
def test_nees_with_the_default_settings_on_truth_records():
    """The issue's consistency figure with the *default* settings (band-limited hold, no
    drift, the change detector on, position noise found from the data), on records from
    continuous-time truth: 60 analytic multisine responses (2-400 Hz, 1.5 s at 1 kHz,
    k/m = 1e4 s^-2, noise 1e-3 of RMS), constant truth. Mean NEES inside the 95 % bounds
    (``scripts/bench_estimation.py --nees 100`` measures the 100-run figure)."""
    from platvib.apps.estimation.truth import multisine_record

    runs = 60
    k, b, m = 1e4, 10.0, 1.0
    nees = []
    for seed in range(runs):
        t, f, y = multisine_record(m, b, k, duration=1.5, band=(2.0, 400.0), seed=seed)
        nees.append(estimate(t, f, y).nees(m, b, k))
    lo, hi = chi2.ppf([0.025, 0.975], 3 * runs) / runs
    assert lo < np.mean(nees) < hi, (np.mean(nees), lo, hi)


@pytest.mark.parametrize(
    "k_over_m,excitation", [(1e2, "random"), (1e4, "random"), (1e6, "random"), (1e4, "chirp")]
)
@pytest.mark.slow
def test_step_in_stiffness_is_tracked(k_over_m, excitation):
    """k + 20 % half-way: within 2 % of the new value from 2 s after the step on."""
    d = simulate(
        mass=1.0,
        stiffness=k_over_m,
        duration=10.0,
        excitation=excitation,
        stiffness_step=0.2,
        seed=3,
    )
    r = estimate(d.time, d.force, d.position, hold="foh")
    after = d.time >= 5.0 + 2.0
    err = np.abs(r.values["stiffness"][after] / d.stiffness[after] - 1)
    assert err.max() < 0.02
    assert r.final.ok


@pytest.mark.slow
def test_non_uniform_time_steps():
    rng = np.random.default_rng(4)
    t = np.cumsum(np.r_[0.0, 1e-3 * (0.6 + 0.8 * rng.random(5999))])
    f = 10.0 * rng.standard_normal(t.size)
    k, b, m = 5e3, 4.0, 0.8
    y = simulate_response(t, f, m, b, k)
    y = y + 1e-3 * np.sqrt(np.mean(y**2)) * rng.standard_normal(t.size)
    est = estimate(t, f, y, hold="foh").final
    assert est.stiffness == pytest.approx(k, rel=0.01)
    assert est.mass == pytest.approx(m, rel=0.01)
    assert abs(est.stiffness - k) < 3 * est.std["stiffness"]


@pytest.mark.parametrize("hold", ["foh", "zoh", "band-limited"])
@pytest.mark.slow
def test_streaming_equals_batch(hold):
    d = simulate(mass=0.5, stiffness=3e3, duration=2.0, seed=9)
    obs = StiffnessObserver(hold=hold)
    out = [obs.step(d.force[0], d.position[0])]
    for i in range(1, d.time.size):
        out.append(obs.step(d.force[i], d.position[i], d.time[i] - d.time[i - 1]))
    first = next(i for i, e in enumerate(out) if e is not None)
    assert first == obs.warmup_samples - 1 and all(e is not None for e in out[first:])
    batch = estimate(d.time, d.force, d.position, hold=hold)
    assert batch.warmup_samples == obs.warmup_samples
    last = obs.check()
    for name in ("stiffness", "damping", "mass"):
        assert getattr(last, name) == pytest.approx(getattr(batch.final, name), rel=1e-9)
        # the history (the batch's final std may be widened by its whiteness check)
        assert last.std[name] == pytest.approx(batch.std[name][-1], rel=1e-6)
    mid = out[first + 100]  # band-limited: the estimate of the sample `lookahead` before
    lag = obs.lookahead
    assert lag == (15 if hold == "band-limited" else 0)
    assert mid.time == pytest.approx(d.time[first + 100 - lag], abs=1e-12)
    assert mid.stiffness == pytest.approx(batch.values["stiffness"][first + 100 - lag], rel=1e-9)


# ---------------------------------------------------------------- honest failure (API)


def _sine_record(n=4000, with_noise=True):
    rng = np.random.default_rng(1)
    t = np.arange(n) / 1000.0
    f = 10.0 * np.sin(2 * np.pi * 12.0 * t)
    y = simulate_response(t, f, 1.0, 6.0, 1e4)
    if with_noise:
        y = y + 1e-3 * np.std(y) * rng.standard_normal(n)
    return t, f, y


def test_no_excitation_pure_sine_and_constant_position_raise():
    t, f, y = _sine_record()
    with pytest.raises(EstimationError, match="single pure sine"):
        estimate(t, f, y)
    with pytest.raises(EstimationError, match="no excitation"):
        estimate(t, np.zeros_like(t), 1e-6 * np.random.default_rng(0).standard_normal(t.size))
    with pytest.raises(EstimationError, match="position is constant"):
        estimate(t, f, np.full_like(t, 2e-3))


def test_weak_excitation_is_reported_from_the_covariance():
    # two tones far below resonance: the mass hardly shows; no single line, yet unidentifiable
    rng = np.random.default_rng(2)
    t = np.arange(3000) / 1000.0
    f = 10.0 * (np.sin(2 * np.pi * 0.3 * t) + np.sin(2 * np.pi * 0.7 * t))
    y = simulate_response(t, f, 1.0, 6.0, 1e4)
    y = y + 1e-2 * np.std(y) * rng.standard_normal(t.size)
    with pytest.raises(EstimationError, match="insufficient excitation"):
        estimate(t, f, y)


@pytest.mark.slow
def test_divergence_is_reported_from_the_nis():
    d = simulate(mass=1.0, stiffness=1e4, duration=3.0, noise=1e-2, seed=5)
    with pytest.raises(EstimationError, match="divergence: mean NIS"):  # no change detector
        estimate(
            d.time,
            d.force,
            d.position,
            position_noise=d.noise / 100,
            hold="foh",
            change_threshold=math.inf,
        )
    r = estimate(
        d.time,
        d.force,
        d.position,
        position_noise=d.noise / 100,
        check=False,
        hold="foh",
        change_threshold=math.inf,
    )
    assert not r.final.ok and r.final.nis > 10
    # with it (the default) the re-opened parameters chase the noise: still refused
    with pytest.raises(EstimationError, match="divergence"):
        estimate(d.time, d.force, d.position, position_noise=d.noise / 100, hold="foh")


@pytest.mark.slow
def test_aliased_natural_frequency_is_reported():
    d = simulate(
        mass=1.32e-4, damping=0.2, stiffness=7500.0, duration=3.0
    )  # f_n 1.2 kHz sampled at 1 kHz
    with pytest.raises(EstimationError):
        estimate(d.time, d.force, d.position, hold="foh")


def test_data_errors():
    t = np.arange(100) / 1e3
    f = np.sin(t)
    y = np.cos(t)
    with pytest.raises(DataError, match="at least 50"):
        check_data(t[:49], f[:49], y[:49])
    bad = y.copy()
    bad[10] = np.nan
    with pytest.raises(DataError, match=r"column 'y'.*sample 11"):
        check_data(t, f, bad)
    tt = t.copy()
    tt[20] = tt[19]
    with pytest.raises(DataError, match=r"column 't'.*increase"):
        check_data(tt, f, y)


# ---------------------------------------------------------------- arm joint


def test_joint_response_is_the_coupled_driving_point_response():
    """Steady state under a sine torque = H_ii(w) = [(K - w^2 M + j w C)^-1]_ii (all DOFs)."""
    from platvib.analysis.linear import linearize
    from platvib.model.spec import load_model

    lin = linearize(load_model("paper"))
    i = lin.free_names.index("theta3")
    rate, f_hz = 10_000.0, 20.0
    t = np.arange(int(3.0 * rate) + 1) / rate
    w = 2 * math.pi * f_hz
    y = joint_response(lin, "theta3", t, np.sin(w * t))
    late = t >= 2.5
    A = np.column_stack([np.sin(w * t[late]), np.cos(w * t[late])])
    (s_, c_), *_ = np.linalg.lstsq(A, y[late], rcond=None)
    H = np.linalg.inv(lin.K - w**2 * lin.M + 1j * w * lin.C)[i, i]
    # y = Im(H e^{jwt}) = Re(H) sin + Im(H) cos
    assert complex(s_, c_) == pytest.approx(H, rel=1e-4)
    # not the locked joint: 1 / (K_ii - w^2 M_ii + j w C_ii) is far off
    h_locked = 1 / (lin.K[i, i] - w**2 * lin.M[i, i] + 1j * w * lin.C[i, i])
    assert abs(h_locked / H - 1) > 0.3


@pytest.mark.slow
def test_one_dof_fit_recovers_a_one_dof_system():
    k, b, m = 5e3, 3.0, 0.7
    t = np.arange(4001) / 1000.0
    f = np.random.default_rng(8).standard_normal(t.size)
    y = simulate_response(t, f, m, b, k)
    fit = one_dof_fit(t, f, y, (2 * k, 0.5 * b, 1.5 * m))
    assert (fit["stiffness"], fit["damping"], fit["mass"]) == pytest.approx((k, b, m), rel=1e-6)
    assert fit["relative_residual"] < 1e-8
    # non-uniform sampling takes the exact step-by-step path
    rng = np.random.default_rng(9)
    tn = np.cumsum(np.r_[0.0, 1e-3 * (0.6 + 0.8 * rng.random(249))])
    fn = rng.standard_normal(tn.size)
    yn = simulate_response(tn, fn, m, b, k)
    fit = one_dof_fit(tn, fn, yn, (2 * k, 0.5 * b, 1.5 * m))
    assert (fit["stiffness"], fit["damping"], fit["mass"]) == pytest.approx((k, b, m), rel=1e-6)


@pytest.mark.slow
def test_joint_estimate_from_measurements_equals_the_simulated_path():
    from platvib.analysis.linear import linearize
    from platvib.model.spec import load_model

    spec = load_model("paper")
    sim = joint_estimate(spec, "theta3", duration=4.0)
    lin = linearize(spec)
    t = np.arange(4001) / 1000.0
    tau = chirp(t, *sim.band_hz, sim.mode["stiffness"] * 1e-3)
    q = joint_response(lin, "theta3", t, tau)
    q_meas = q + 1e-3 * np.sqrt(np.mean(q**2)) * np.random.default_rng(0).standard_normal(t.size)
    meas = joint_estimate(spec, "theta3", torque=tau, deflection=q_meas, time=t)
    assert meas.band_hz is None
    for name in ("stiffness", "damping", "mass", "natural_frequency_hz"):
        assert meas.fit[name] == pytest.approx(sim.fit[name], rel=1e-9)
        assert getattr(meas.result.final, name) == pytest.approx(
            getattr(sim.result.final, name), rel=1e-9
        )


@pytest.mark.parametrize("joint", ["theta2", "theta3"])
@pytest.mark.slow
def test_joint_estimate_matches_the_coupled_models_best_one_dof_fit(joint):
    """A chirp over the dominant mode's band at a joint of the coupled paper model.

    The estimate matches the model's best 1-DOF fit of its own response (f_n to 0.1 %,
    k and inertia to 0.5 %, damping to 2 %), which sits at the dominant coupled mode
    (f_n within 1 %), not at the locked-joint sqrt(K_ii/M_ii) (theta2: 10.0 Hz against
    9.38 Hz; theta3: 19.3 Hz against 28.7 Hz).
    """
    from platvib.model.spec import load_model

    je = joint_estimate(load_model("paper"), joint)
    err = je.errors()
    assert abs(err["natural_frequency_hz"]) < 1e-3
    assert abs(err["stiffness"]) < 5e-3 and abs(err["mass"]) < 5e-3
    assert abs(err["damping"]) < 0.02
    fn = je.result.final.natural_frequency_hz
    assert fn == pytest.approx(je.mode["natural_frequency_hz"], rel=0.01)
    assert abs(fn / je.locked["natural_frequency_hz"] - 1) > 0.05
    assert je.locked["natural_frequency_hz"] == pytest.approx(
        math.sqrt(je.locked["stiffness"] / je.locked["mass"]) / (2 * math.pi)
    )
    lo, hi = je.band_hz
    assert lo < je.mode["natural_frequency_hz"] < hi


# ---------------------------------------------------------------- CLI


def _write(path, t, f, y, header="t,f,y"):
    with open(path, "w") as fh:
        fh.write(header + "\n")
        for row in zip(t, f, y):
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    return str(path)


@pytest.mark.slow
def test_cli_estimate_file_json(tmp_path, capsys):
    d = simulate(mass=1.0, stiffness=1e4, duration=3.0, seed=6)
    path = _write(tmp_path / "d.csv", d.time, d.force, d.position, header="time,F,pos")
    code = main(
        [
            "estimate",
            path,
            "--time",
            "time",
            "--force",
            "F",
            "--position",
            "pos",
            "--json",
        ]
    )
    out = capsys.readouterr()
    assert code == 0
    doc = json.loads(out.out)
    keys = {"stiffness", "damping", "mass", "natural_frequency_hz", "damping_ratio", "std"}
    assert keys <= set(doc) and doc["samples"] == d.time.size
    assert {"stiffness", "damping", "mass"} <= set(doc["std"])
    assert doc["stiffness"] == pytest.approx(1e4, rel=0.01)
    t, f, y = load_csv(path, time="time", force="F", position="pos")
    np.testing.assert_array_equal(y, d.position)


@pytest.mark.slow
def test_cli_demo_writes_plot(tmp_path, capsys):
    png = tmp_path / "conv.png"
    code = main(["estimate", "--demo", "--duration", "2", "--plot", str(png)])
    out = capsys.readouterr().out
    assert code == 0 and png.stat().st_size > 10_000
    assert "truth" in out and "stiffness" in out


def _csv_cases(tmp_path):
    t, f, y = _sine_record(1000)
    rng = np.random.default_rng(0)
    rec = simulate(mass=1.0, stiffness=1e4, duration=1.0)
    ct, cf, cy = rec.time, rec.force, rec.position
    nan_y = cy.copy()
    nan_y[7] = np.nan
    back_t = ct.copy()
    back_t[30] = back_t[28]
    return {
        "nan": (_write(tmp_path / "nan.csv", ct, cf, nan_y), "column 'y'"),
        "time": (_write(tmp_path / "time.csv", back_t, cf, cy), "column 't'"),
        "missing": (_write(tmp_path / "miss.csv", ct, cf, cy, header="t,f,z"), "column 'y'"),
        "short": (_write(tmp_path / "short.csv", ct[:40], cf[:40], cy[:40]), "at least 50"),
        "sine": (_write(tmp_path / "sine.csv", t, f, y), "pure sine"),
        "no excitation": (
            _write(tmp_path / "zero.csv", t, 0 * f, 1e-6 * rng.standard_normal(t.size)),
            "no excitation",
        ),
        "constant": (_write(tmp_path / "const.csv", t, f, np.full_like(t, 1e-3)), "constant"),
    }


@pytest.mark.parametrize(
    "case", ["nan", "time", "missing", "short", "sine", "no excitation", "constant"]
)
def test_cli_failures_exit_2_with_one_line(tmp_path, capsys, case):
    path, text = _csv_cases(tmp_path)[case]
    code = main(["estimate", path])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and text in lines[0] and path in lines[0]


@pytest.mark.slow
def test_cli_joint(capsys):
    code = main(["estimate", "--joint", "theta3", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["joint"] == "theta3"
    assert doc["stiffness"] == pytest.approx(doc["model"]["fit"]["stiffness"], rel=0.005)
    assert abs(doc["relative_error"]["natural_frequency_hz"]) < 0.001
    assert {"fit", "mode", "locked"} <= set(doc["model"])
    code = main(["estimate", "--joint", "nope"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "unknown joint 'nope'" in err[0]


def test_cli_binary_file_exits_2_with_one_line(tmp_path, capsys):
    path = tmp_path / "bin.csv"
    path.write_bytes(b"t,f,y\n\xff\xfe\x00\x01,2,3\n" * 60)
    code = main(["estimate", str(path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and str(path) in err[0] and "UTF-8" in err[0]


@pytest.mark.parametrize(
    "extra,field", [(["--rate", "1e12"], "--rate"), (["--duration", "1e9"], "--duration")]
)
def test_cli_demo_too_many_samples_exits_2(capsys, extra, field):
    code = main(["estimate", "--demo", *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and field in err[0] and "at most" in err[0]
