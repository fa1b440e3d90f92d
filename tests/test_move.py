"""Platform moves: profiles, the exact time response, shapers, the planner.

References that share no code with what they check: ruckig (jerk-limited profiles), the
step response of a damped oscillator in closed form, ``scipy.integrate.solve_ivp`` at tight
tolerance (the multi-DOF response), true maxima on dense grids of those references.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import make_link, make_spec, random_chain
from scipy.integrate import solve_ivp

from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes
from platvib.analysis.platform_input import platform_input_matrix
from platvib.apps.move.plan import plan_move, shaped_modes, system_for
from platvib.apps.move.profiles import Profile, from_csv, rest_to_rest, sampled, shaped
from platvib.apps.move.shapers import DESIGNERS, Mode, design
from platvib.errors import ArgumentError
from platvib.model.spec import load_model


def _exact_kinematics(profile: Profile, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and position by dense trapezoidal integration (an independent check)."""
    a = profile.at(t)
    v = np.concatenate([[0.0], np.cumsum(np.diff(t) * (a[1:] + a[:-1]) / 2)])
    x = np.concatenate([[0.0], np.cumsum(np.diff(t) * (v[1:] + v[:-1]) / 2)])
    return v, x


@pytest.mark.parametrize("jerk", [None, 6.0, 40.0])
@pytest.mark.parametrize("distance", [0.05, 1.0, -2.5])
def test_rest_to_rest_within_limits(distance, jerk):
    vmax, amax = 0.8, 1.5
    prof = rest_to_rest(distance, vmax, amax, jerk)
    v, x = prof.integrals()
    assert x[-1] == pytest.approx(distance, abs=1e-12)
    assert abs(v[-1]) < 1e-12
    assert np.max(np.abs(prof.acceleration)) <= amax * (1 + 1e-12)
    assert prof.peak_velocity() <= vmax * (1 + 1e-12)
    t = np.linspace(0, prof.duration, 200001)
    vd, xd = _exact_kinematics(sampled(prof, 1e-3), t)
    # the dense reference smears each step of acceleration over one 1e-5 s interval
    assert np.max(np.abs(vd)) <= vmax * (1 + 1e-4)
    assert xd[-1] == pytest.approx(distance, rel=1e-4)


@pytest.mark.parametrize("distance", [0.05, 1.0, 3.0])
def test_jerk_limited_profile_matches_ruckig(distance):
    """Same duration as ruckig's time-optimal move, same acceleration everywhere."""
    from platvib.apps.move.jerk import ruckig_move

    mine = rest_to_rest(distance, 0.8, 1.5, 5.0)
    ref = ruckig_move(distance, 0.8, 1.5, 5.0)
    assert mine.duration == pytest.approx(ref.duration, rel=1e-9)
    t = np.linspace(0, ref.duration, 2001)
    np.testing.assert_allclose(mine.at(t), ref.at(t), atol=1e-7)


def test_shaped_profile_is_rest_to_rest_within_limits():
    base = rest_to_rest(0.7, 0.8, 2.0)
    s = design("zvd", [Mode(3.0, 0.05), Mode(8.0, 0.02)])
    prof = shaped(base, s.times_s, s.amplitudes)
    v, x = prof.integrals()
    assert x[-1] == pytest.approx(0.7, abs=1e-12) and abs(v[-1]) < 1e-12
    assert np.max(np.abs(prof.acceleration)) <= 2.0 * (1 + 1e-12)
    assert prof.peak_velocity() <= 0.8 * (1 + 1e-12)
    assert prof.duration == pytest.approx(base.duration + s.duration, abs=1e-12)
    fine = sampled(prof, 1e-3)
    assert np.max(np.diff(fine.time_s)) <= 1e-3 + 1e-15


def _pendulum(zeta_damping=3.0, theta=1.0):
    spec = make_spec(
        [
            make_link(
                a=0.5, mass=2.0, inertia=(2e-3, 3e-3, 4e-3), stiffness=800.0, damping=zeta_damping
            )
        ],
        mount_rpy=(math.pi / 2, 0.0, 0.0),
        gravity=0.0,
    )
    return linearize(spec, [theta])


@pytest.mark.slow
def test_single_dof_residual_against_the_closed_form_step_response():
    """x'' + 2 zeta w x' + w^2 x = f u(t), u a trapezoid: a sum of closed-form step responses."""
    lin = _pendulum()
    m, c, k = lin.M[0, 0], lin.C[0, 0], lin.K[0, 0]
    f = -platform_input_matrix(lin)[0, 0] / m
    w, zeta = math.sqrt(k / m), c / (2 * math.sqrt(k * m))
    wd = w * math.sqrt(1 - zeta**2)
    prof = rest_to_rest(0.3, 0.5, 2.0)
    steps_t = prof.time_s
    jumps = np.diff(np.concatenate([[0.0], prof.acceleration]))

    def x_of(t):
        out = np.zeros_like(t)
        for tk, du in zip(steps_t, jumps):
            s = np.clip(t - tk, 0.0, None)
            g = 1 - np.exp(-zeta * w * s) * (np.cos(wd * s) + zeta * w / wd * np.sin(wd * s))
            out += du * f / w**2 * g
        return out

    jx = lin.tool_jacobian[0, 0]
    tau = np.linspace(0, 3.0, 1_500_001)
    ref_peak = np.max(np.abs(jx * x_of(prof.duration + tau)))
    system = system_for(lin, "x")
    peak = system.decay(prof).peaks()[0]
    assert peak == pytest.approx(ref_peak, rel=1e-9)
    t = np.linspace(0, prof.duration + 0.5, 301)
    np.testing.assert_allclose(
        system.history(prof, t)[0], jx * x_of(t), rtol=0, atol=1e-12 * ref_peak + 1e-15
    )


def _ivp_response(lin, b, profile, tail_s, n_out=200001):
    """End state by solve_ivp (DOP853, rtol 1e-12) segment by segment; then the free decay."""
    n = lin.n
    minv = np.linalg.inv(lin.M)

    def rhs(t, x):
        u = np.interp(t, seg_t, seg_a)
        return np.concatenate([x[n:], minv @ (-lin.C @ x[n:] - lin.K @ x[:n] - b * u)])

    x = np.zeros(2 * n)
    t, a = profile.time_s, profile.acceleration
    for k in range(t.size - 1):
        if t[k + 1] > t[k]:
            seg_t, seg_a = t[k : k + 2], a[k : k + 2]
            x = solve_ivp(rhs, (t[k], t[k + 1]), x, method="DOP853", rtol=1e-12, atol=1e-16).y[
                :, -1
            ]
    seg_t, seg_a = np.array([0.0, 1.0]), np.zeros(2)
    sol = solve_ivp(rhs, (0, tail_s), x, method="DOP853", rtol=1e-12, atol=1e-16, dense_output=True)
    tau = np.linspace(0, tail_s, n_out)
    return lin.tool_jacobian @ x[:n], lin.tool_jacobian @ sol.sol(tau)[:n]


@pytest.mark.parametrize("which", ["paper", "random", "ur5"])
@pytest.mark.slow
def test_multi_dof_response_against_solve_ivp(which, rng):
    if which == "paper":
        lin = linearize(load_model("paper"))
    elif which == "ur5":
        lin = linearize(load_model("ur5"), rigid=True)
    else:
        lin = linearize(random_chain(rng, 4, isolated=True), rng.uniform(-2, 2, 4))
    for axis in ("x", "yaw"):
        col = 0 if axis == "x" else 2
        b = platform_input_matrix(lin)[:, col]
        base = rest_to_rest(0.4, 0.6, 1.8, 12.0)
        s = design("zv", [Mode(4.0, 0.05)])
        prof = shaped(base, s.times_s, s.amplitudes)
        end_ref, tail = _ivp_response(lin, b, prof, 2.0)
        system = system_for(lin, axis)
        end = system.history(prof, [prof.duration])[:, 0]
        scale = np.max(np.abs(tail))
        np.testing.assert_allclose(end, end_ref, atol=1e-8 * scale)
        peaks = system.decay(prof).peaks()
        ref = np.max(np.abs(tail), axis=1)
        # the module's refined peak is the true maximum: at least the dense sample's, and
        # within the dense grid's own resolution (2e5 points over 2 s) of it
        assert np.all(peaks >= ref * (1 - 1e-8))
        assert np.all(peaks <= ref * (1 + 1e-4) + 1e-12 * scale)


def test_modal_frequencies_are_those_of_modes():
    lin = linearize(load_model("paper"))
    system = system_for(lin, "x")
    lam = system.eigenvalues[system.eigenvalues.imag > 0]
    ref = modes(lin).eigenvalues
    np.testing.assert_allclose(np.sort(np.abs(lam)), np.sort(np.abs(ref)), rtol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["zv", "zvd", "ei", "ei2"])
def test_classical_shapers_on_one_mode(name):
    """On the design mode ZV, ZVD, ei2 leave nothing (EI leaves vtol); the shaped 1-DOF
    move's residual (closed form above, via solve_ivp here) follows."""
    lin = _pendulum(zeta_damping=1.0)
    system = system_for(lin, "x")
    (mode,) = [
        Mode(abs(lam) / 2 / math.pi, -lam.real / abs(lam))
        for lam in system.eigenvalues
        if lam.imag > 0
    ]
    s = DESIGNERS[name]([mode])
    assert np.all(s.amplitudes >= 0) and s.amplitudes.sum() == pytest.approx(1.0, abs=1e-12)
    base = rest_to_rest(0.3, 0.5, 2.0)
    b = platform_input_matrix(lin)[:, 0]
    _, tail_u = _ivp_response(lin, b, base, 1.5, 30001)
    _, tail_s = _ivp_response(lin, b, shaped(base, s.times_s, s.amplitudes), 1.5, 30001)
    ratio = np.max(np.abs(tail_s)) / np.max(np.abs(tail_u))
    limit = {"zv": 1e-6, "zvd": 1e-6, "ei": 0.06, "ei2": 1e-2}[name]
    assert ratio <= limit


def test_auto_meets_the_acceptance_on_the_paper_model(rng):
    """Shaped residual <= 5 % of unshaped with every frequency off by +-20 %, added time
    within 1.5 periods of the lowest mode shaped (poses drawn at random)."""
    spec = load_model("paper")
    for _ in range(3):
        q = rng.uniform(-1.5, 1.5, 6)
        lin = linearize(spec, q)
        r = plan_move(
            lin,
            "x",
            distance=1.0,
            vmax=0.8,
            amax=2.0,
            shaper="auto",
            tolerance=1e-9,
            compare_jerk_limited=False,
        )
        assert r.robustness["meets"]
        assert max(r.robustness["ratios"]) <= 0.05
        lowest = min(m.frequency_hz for m in r.modes)
        assert r.move_time_s - r.unshaped.duration <= 1.5 / lowest


def test_bad_moves_are_refused(tmp_path):
    for kw in (
        dict(distance=0.0, vmax=1, amax=1),
        dict(distance=1.0, vmax=0, amax=1),
        dict(distance=1.0, vmax=1, amax=-1),
        dict(distance=1.0, vmax=1, amax=1, jerk=0.0),
    ):
        with pytest.raises(ArgumentError):
            rest_to_rest(**kw)
    path = tmp_path / "p.csv"
    t = np.arange(0, 1.0001, 0.001)
    path.write_text("time_s,acceleration_m_s2\n" + "\n".join(f"{x},{np.sin(np.pi * x)}" for x in t))
    with pytest.raises(ArgumentError, match="rest"):
        from_csv(str(path))
    path.write_text("time_s,acceleration_m_s2\n0,0\n0.5,1\n1.0,0\n")
    with pytest.raises(ArgumentError, match="gap"):
        from_csv(str(path))
    t = np.arange(0, 2.0001, 0.001)
    a = np.sin(2 * np.pi * t / 2.0)
    path.write_text(
        "time_s,acceleration_m_s2\n" + "\n".join(f"{x:.6f},{y:.12f}" for x, y in zip(t, a))
    )
    prof = from_csv(str(path))
    assert prof.duration == pytest.approx(2.0)


def test_shaped_decay_without_the_profile_is_the_profiles():
    """Linearity and time invariance: the residual of a shaped move from the unshaped one's
    end state times the shaper's factor equals the shaped profile's own (internal check)."""
    lin = linearize(load_model("paper"))
    system = system_for(lin, "x")
    base = rest_to_rest(0.6, 0.7, 1.5, 20.0)
    s = design("ei", shaped_modes(system, base))
    direct = system.decay(shaped(base, s.times_s, s.amplitudes)).peaks()
    fast = system.shaped_decay(system.end_state(base), s.times_s, s.amplitudes).peaks()
    np.testing.assert_allclose(fast, direct, rtol=1e-9)
