"""The drive simulator's integrator: the exponential Runge-Kutta scheme (order, error
estimate, dense output, phi functions) on problems with independent references, and the
drive with the arm moving against ``solve_ivp`` of the equations' other implementation
(:meth:`platvib.apps.simulate.drive._Drive.rhs`) at tight tolerances."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from platvib.analysis.linear import linearize
from platvib.apps.move.profiles import rest_to_rest
from platvib.apps.simulate.drive import simulate_drive
from platvib.apps.simulate.integrator import ExponentialRK4, phi_scalar
from platvib.apps.simulate.moving import JointTrajectory
from platvib.errors import UnstableError
from platvib.model.spec import load_model


def test_phi_functions_match_the_exponential_of_the_augmented_matrix():
    """``[e^z, phi_1, phi_2, phi_3]`` against the first row of ``expm`` of the 4x4 matrix
    ``[[z, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0]]``, on both sides of the
    series' radius and for stiff, damped and oscillatory points."""
    points = np.array([1e-9, 0.02 + 0.3j, -0.5 + 0.9j, 0.999, 1.001, -3 + 7j, -0.1 + 7.5j, -40])
    phis = phi_scalar(points, 3)
    for i, z in enumerate(points):
        big = np.zeros((4, 4), dtype=complex)
        big[0, 0] = z
        big[0, 1] = big[1, 2] = big[2, 3] = 1.0
        ref = expm(big)[0]
        for k in range(4):
            assert abs(phis[k][i] - ref[k]) <= 1e-13 * abs(ref[k]), (z, k)


def _forced_duffing():
    """``x'' + 0.4 x' + 400 x = -80 x^3 + sin 3t``: the linear part ``L`` and the rest."""
    lin = np.array([[0.0, 1.0], [-400.0, -0.4]])

    def rest(t, z):
        return np.array([-80.0 * z[0] ** 3 + np.sin(3.0 * t)])

    def full(t, z):
        return lin @ z + np.concatenate([[0.0], rest(t, z)])

    return lin, rest, full


def _run(lin, rest, h, t_end, z0):
    rk = ExponentialRK4(1)
    rk.set_linear(lin)
    z, t, n0 = np.array(z0, dtype=float), 0.0, rest(0.0, z0)
    est = []
    for _ in range(int(round(t_end / h))):
        z, n0, err = rk.step(t, z, h, n0, rest)
        t += h
        est.append(np.abs(err).max())
    return z, rk, max(est)


def test_exponential_rk4_is_fourth_order_and_its_estimate_bounds_the_error():
    """Global error against DOP853 at rtol 1e-12 falls 16-fold per halving of the step (order
    4; measured 16.0-16.1), and the embedded estimate of one step exceeds the global error
    of a step's worth (it is the lower order's error)."""
    lin, rest, full = _forced_duffing()
    z0 = [0.3, 0.0]
    ref = solve_ivp(full, (0.0, 2.0), z0, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
    errors = []
    for h in (0.02, 0.01, 0.005):
        z, _, est = _run(lin, rest, h, 2.0, z0)
        errors.append(np.abs(z - ref).max())
        assert est > errors[-1] / (2.0 / h)
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 13.0) & (ratios < 20.0)), ratios


def test_dense_output_inside_a_step_is_third_order_accurate():
    """Half way through the last step of a 1 s run: within 1e-6 of DOP853 at a 10 ms step,
    and the error falls at least 8-fold when the step is halved."""
    lin, rest, full = _forced_duffing()
    z0 = [0.3, 0.0]
    errors = []
    for h in (0.01, 0.005):
        _, rk, _ = _run(lin, rest, h, 1.0, z0)
        t_half = 1.0 - 0.5 * h
        ref = solve_ivp(full, (0.0, t_half), z0, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
        errors.append(np.abs(rk.dense(0.5) - ref).max())
    assert errors[0] <= 1e-6
    assert errors[0] / errors[1] >= 8.0, errors


def _arm_drive(axis: str):
    spec = load_model("paper")
    q0, q1 = spec.configurations["home"], spec.configurations["folded"]
    lin = linearize(spec, list(q0))
    prof = rest_to_rest(0.02 if axis == "x" else 0.05, 0.1, 1.0)  # 0.3 s, 0.6 s
    traj = JointTrajectory(q0, q1, prof.duration)
    t = np.arange(0.0, prof.duration + 0.15, 1e-3)
    return lin, prof, traj, t


@pytest.mark.parametrize("axis", ["x", "yaw"])
@pytest.mark.slow
def test_drive_with_the_arm_moving_matches_solve_ivp_of_the_other_implementation(axis):
    """Home to folded (up to 2.4 rad) during a short drive, through the profile's end: the
    tool deviation within 1e-4 of its peak of DOP853 at rtol 1e-7 integrating
    ``_Drive.rhs`` (its own kinematics, feedforward and mass matrix; measured 2e-7)."""
    lin, prof, traj, t = _arm_drive(axis)
    fast = simulate_drive(lin, axis, prof, t, trajectory=traj)
    ref = simulate_drive(
        lin, axis, prof, t, trajectory=traj, method="DOP853", rtol=1e-7, atol=1e-13
    )
    peak = np.abs(ref.tool_deviation).max()
    assert peak > 1e-6
    assert np.abs(fast.tool_deviation - ref.tool_deviation).max() <= 1e-4 * peak
    assert fast.stats["linearisations"] > 1  # the arm's motion re-linearised the exact part


def test_the_error_check_halves_the_step_and_refuses_an_unreachable_tolerance():
    lin, prof, traj, t = _arm_drive("x")
    loose = simulate_drive(lin, "x", prof, t, trajectory=traj)
    tight = simulate_drive(lin, "x", prof, t, trajectory=traj, rtol=1e-10)
    assert tight.stats["halvings"] > loose.stats["halvings"]
    assert (
        np.abs(tight.tool_deviation - loose.tool_deviation).max()
        <= 1e-4 * np.abs(tight.tool_deviation).max()
    )
    with pytest.raises(UnstableError, match="halvings"):
        simulate_drive(lin, "x", prof, t, trajectory=traj, rtol=0.0, atol=0.0)
