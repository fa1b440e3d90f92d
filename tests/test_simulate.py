"""Time-domain truth: the nonlinear simulation and the sinestream estimate.

Closed-form cases first (a one-DOF oscillator on a moving base, the phi functions,
the input derivatives), then internal consistency (equilibrium, energy, convergence
under step halving, harmonics growing with amplitude), then the sinestream against
the analytic response (built-in model with and without isolator, random D-H chains),
then a cross-library check against scipy's solve_ivp, and the command line.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import make_link, make_spec, random_chain

from platvib.analysis.frf import frf
from platvib.analysis.kinematics import chain_points
from platvib.analysis.linear import linearize
from platvib.apps.simulate import (
    Chirp,
    Profile,
    Simulator,
    Sine,
    phi_functions,
    sinestream,
    solve_ivp_sinestream,
)
from platvib.cli import main
from platvib.model.spec import load_model

#: The issue's acceptance limits.
MAG_TOL = 0.01
PHASE_TOL_DEG = 2.0


def _undamped(spec):
    links = tuple(dataclasses.replace(lk, damping=0.0, damping_ratio=None) for lk in spec.links)
    iso = spec.isolator
    if iso is not None:
        iso = dataclasses.replace(iso, damping=0.0, damping_ratio=None)
    return dataclasses.replace(spec, links=links, isolator=iso)


@pytest.fixture(scope="module")
def paper():
    return load_model("paper")


# --------------------------------------------------------------------------- closed form


def test_phi_functions_scalar_closed_form():
    z = -0.7
    phis = phi_functions(np.array([[z]]), 1.0, 3)
    expect = [
        math.exp(z),
        (math.exp(z) - 1) / z,
        (math.exp(z) - 1 - z) / z**2,
        (math.exp(z) - 1 - z - z * z / 2) / z**3,
    ]
    assert np.allclose([p[0, 0] for p in phis], expect, rtol=1e-12, atol=0)


@pytest.mark.parametrize(
    "excitation",
    [
        Sine(2e-3, 7.0, ramp_s=0.3),
        Chirp(1e-3, 2.0, 20.0, 1.0, ramp_s=0.2),
        Profile(np.linspace(0, 1, 41), 1e-2 * np.sin(np.linspace(0, 1, 41) * 9.0) ** 2),
    ],
    ids=["sine", "chirp", "profile"],
)
def test_input_derivatives_match_finite_differences(excitation):
    t = np.linspace(0.05, 0.95, 37) + 0.0071  # off the profile's knots (x''' jumps there)
    eps = 1e-6
    u = excitation(t)
    up, um = excitation(t + eps), excitation(t - eps)
    scale = np.abs(u).max(axis=0)
    assert np.allclose((up[:, 0] - um[:, 0]) / (2 * eps), u[:, 1], atol=1e-6 * scale[1] + 1e-12)
    assert np.allclose((up[:, 1] - um[:, 1]) / (2 * eps), u[:, 2], atol=1e-5 * scale[2] + 1e-10)


def test_sine_ramp_is_smooth_and_reaches_amplitude():
    sine = Sine(1e-3, 5.0, ramp_s=0.4)
    u = sine(np.array([0.0, 0.4 + 0.05]))
    assert np.allclose(u[0], 0.0)  # starts at rest: no jump in x, x', x''
    assert u[1, 0] == pytest.approx(1e-3 * math.sin(2 * math.pi * 5.0 * 0.45), rel=1e-12)


def _oscillator(mass=2.0, stiffness=8.0e3, damping=12.0):
    """A vertical prismatic link on rigid wheels: m d'' + c d' + k d = -m x''."""
    link = make_link(
        "prismatic",
        mass=mass,
        com=(0.0, 0.0, 0.05),
        stiffness=stiffness,
        damping=damping,
    )
    return make_spec([link], configurations={"default": [0.0]})


@pytest.mark.slow
def test_sinestream_of_base_excited_oscillator_matches_closed_form():
    m, k, c = 2.0, 8.0e3, 12.0
    lin = linearize(_oscillator(m, k, c))
    freq = np.array([3.0, 9.0, math.sqrt(k / m) / (2 * math.pi), 30.0])
    w = 2 * math.pi * freq
    rel = m * w**2 / (k - m * w**2 + 1j * w * c)  # d / x
    absolute = (k + 1j * w * c) / (k - m * w**2 + 1j * w * c)  # tool z / x
    # the residual transient is what limits the estimate: settle to 1e-5 of it
    est = sinestream(lin, freq, outputs=("d1", "ee_z"), amplitude_m=1e-3, settle_tolerance=1e-5)
    assert np.allclose(est.response[0], rel, rtol=2e-5, atol=0)
    assert np.allclose(est.response[1], absolute, rtol=2e-5, atol=0)
    # a vertical prismatic chain is linear: no harmonics at any amplitude
    assert est.harmonics.max() < 1e-6


# --------------------------------------------------------------------------- consistency


def test_configuration_is_the_loaded_equilibrium(paper):
    for spec in (paper.rigid(), paper):
        sim = Simulator(linearize(spec))
        acc = sim.acceleration(np.zeros(2 * sim.n), np.zeros(3))
        assert np.abs(acc).max() < 1e-9


def test_nonlinear_dynamics_linearise_to_the_linear_model(paper):
    """Finite differences of the nonlinear accelerations give -M^-1 K, -M^-1 C, M^-1 b."""
    sim = Simulator(linearize(paper))
    n = sim.n
    eps = 1e-7
    jac = np.zeros((n, 2 * n))
    for i in range(2 * n):
        dz = np.zeros(2 * n)
        dz[i] = eps
        jac[:, i] = (sim.acceleration(dz, np.zeros(3)) - sim.acceleration(-dz, np.zeros(3))) / (
            2 * eps
        )
    assert np.allclose(jac, sim.A[n:], rtol=1e-5, atol=1e-6 * np.abs(sim.A[n:]).max())
    du = np.array([0.0, 0.0, 1e-2])  # the accelerations are affine in x'': a large step is exact
    bm = (sim.acceleration(np.zeros(2 * n), du) - sim.acceleration(np.zeros(2 * n), -du)) / (2e-2)
    assert np.allclose(bm, sim.B[n:, 2], rtol=1e-6, atol=1e-9)


def _rocking(paper, tyre: bool):
    from platvib.model.platform import rocking

    corners = [(sx * 0.4, sy * 0.3, -0.15) for sx in (1, -1) for sy in (1, -1)]
    spec = rocking(paper, corners)
    if tyre:
        spec = spec.with_isolator(tyre_stiffness=8e5, tyre_damping=300.0)
    return spec


@pytest.mark.parametrize("tyre", [False, True])
def test_rocking_springs_linearise_to_the_linear_model(paper, tyre):
    """Mounts and tyres as nonlinear springs at their points: the configuration is their
    loaded equilibrium, and finite differences give A (with the preload stiffness) and B."""
    lin = linearize(_rocking(paper, tyre), config="folded")
    sim = Simulator(lin)
    n = sim.n
    assert sim.springs is not None
    assert np.abs(sim.acceleration(np.zeros(2 * n), np.zeros(3))).max() < 1e-9
    eps = 1e-7
    jac = np.zeros((n, 2 * n))
    for i in range(2 * n):
        dz = np.zeros(2 * n)
        dz[i] = eps
        jac[:, i] = (sim.acceleration(dz, np.zeros(3)) - sim.acceleration(-dz, np.zeros(3))) / (
            2 * eps
        )
    assert np.allclose(jac, sim.A[n:], rtol=1e-5, atol=1e-6 * np.abs(sim.A[n:]).max())
    # the preload stiffness is in A: it is ~ -393 N m/rad on the pitch row (~ 2 % of k a^2)
    i_p = lin.free_names.index("pitch_s")
    assert abs(lin.K[i_p, i_p] - lin.K_spring[i_p, i_p]) > 300.0
    # input columns: x enters nonlinearly (tyres), x' and x'' affinely (a large step is exact)
    for j, step in enumerate((1e-6, 1e-3, 1e-2)):
        du = np.zeros(3)
        du[j] = step
        b = (sim.acceleration(np.zeros(2 * n), du) - sim.acceleration(np.zeros(2 * n), -du)) / (
            2 * step
        )
        scale = max(np.abs(sim.B[n:, j]).max(), 1.0)
        assert np.allclose(b, sim.B[n:, j], rtol=1e-6, atol=1e-8 * scale)


def test_rocking_energy_is_conserved(paper):
    """The spring potential of the nonlinear mounts and tyres matches their forces."""
    spec = _rocking(paper, True)
    links = tuple(dataclasses.replace(lk, damping=0.0, damping_ratio=None) for lk in spec.links)
    spec = dataclasses.replace(spec, links=links).with_mounts(damping=0.0)
    sim = Simulator(linearize(spec.with_isolator(tyre_damping=0.0)))
    assert np.abs(sim.C).max() == 0.0
    z0 = np.zeros(2 * sim.n)
    z0[: sim.n] = 0.01  # 10 mm / 10 mrad on every DOF
    e0 = sim.energy(z0)
    drift = []
    for step in (1e-4, 5e-5):
        hist = sim.free_vibration(z0, 0.05, step)
        energy = np.array([sim.energy(z) for z in hist.state[:: max(1, len(hist.state) // 200)]])
        drift.append(float(np.abs(energy / e0 - 1).max()))
    assert drift[-1] < 1e-5
    assert drift[0] > drift[1]


def test_energy_is_conserved_without_damping_and_input(paper):
    spec = _undamped(paper)
    sim = Simulator(linearize(spec))
    z0 = np.zeros(2 * sim.n)
    z0[: sim.n] = 0.02  # 20 mm / 20 mrad on every DOF: well into the nonlinear range
    e0 = sim.energy(z0)
    drift = []
    for step in (1e-4, 5e-5, 2.5e-5):
        hist = sim.free_vibration(z0, 0.1, step)
        energy = np.array([sim.energy(z) for z in hist.state[:: max(1, len(hist.state) // 400)]])
        drift.append(float(np.abs(energy / e0 - 1).max()))
    assert drift[-1] < 1e-6
    assert drift[0] > drift[1] > drift[2]  # and it converges with the step


@pytest.mark.slow
def test_halving_the_step_changes_the_estimate_less_than_its_tolerance(paper):
    lin = linearize(paper.rigid())
    freq = np.array([2.0, 9.0, 30.0, 95.0])
    tol = 1e-3
    kw = dict(outputs=("theta6", "ee_z"), amplitude_m=1e-3)
    coarse = sinestream(lin, freq, steps_per_period=16, max_step_s=4e-3, **kw)
    fine = sinestream(lin, freq, steps_per_period=32, max_step_s=2e-3, **kw)
    change = np.abs(fine.response / coarse.response - 1).max()
    assert change < tol


def test_harmonics_grow_with_amplitude(paper):
    """The nonlinear model shows its nonlinearity: 2nd harmonic ~ amplitude."""
    lin = linearize(paper.rigid())
    sim = Simulator(lin)
    freq = [9.0]
    small = sinestream(lin, freq, outputs=("theta6",), amplitude_m=1e-4, simulator=sim)
    large = sinestream(lin, freq, outputs=("theta6",), amplitude_m=1e-3, simulator=sim)
    linear = sinestream(lin, freq, outputs=("theta6",), amplitude_m=1e-3, linear=True)
    ratio = large.harmonics[0, 0, 0] / small.harmonics[0, 0, 0]
    assert 5.0 < ratio < 20.0
    assert large.harmonics[0, 0, 0] > 1e-3
    assert linear.harmonics[0, 0, 0] < 1e-4  # leakage of the residual transient only


# --------------------------------------------------------------------------- vs analytic


def _check(lin, outputs, freq, **kw):
    est = sinestream(lin, freq, outputs=outputs, **kw)
    cmp = est.compare(frf(lin, outputs, freq))
    assert cmp["max_rel_error"] < MAG_TOL, cmp
    assert cmp["max_phase_error_deg"] < PHASE_TOL_DEG, cmp
    return cmp


@pytest.mark.parametrize("variant", ["rigid", "isolated"])
@pytest.mark.slow
def test_small_amplitude_sinestream_matches_analytic_paper(paper, variant):
    spec = paper.rigid() if variant == "rigid" else paper
    freq = np.linspace(1.0, 100.0, 12)
    cmp = _check(linearize(spec), ("theta6", "ee_z"), freq)
    # far inside the limits: the agreement is the integrator's, not luck
    assert cmp["max_rel_error"] < 1e-3


@pytest.mark.slow
def test_small_amplitude_sinestream_matches_analytic_without_gravity(paper):
    freq = np.linspace(2.0, 80.0, 6)
    _check(linearize(paper.without_gravity()), ("theta6", "ee_z"), freq)


@pytest.mark.parametrize("case", ["tyre", "rocking", "rocking-tyre"])
@pytest.mark.slow
def test_small_amplitude_sinestream_matches_analytic_tyre_and_rocking(paper, case):
    """Under a tyre nothing is prescribed (the ground acts through the tyre spring and
    damper); on a rocking platform the body's heave/pitch/roll follow the wheels (or, on
    tyres, the mounts and tyres are nonlinear springs with their preload)."""
    if case == "tyre":
        spec = paper.with_isolator(tyre_stiffness=1.0e6, tyre_damping=500.0)
    elif case == "rocking-tyre":
        spec = _rocking(paper, True)
    else:
        from platvib.model.platform import rocking

        corners = [(sx * 0.4, sy * 0.3, -0.15) for sx in (1, -1) for sy in (1, -1)]
        spec = rocking(paper, corners)
    _check(linearize(spec), ("theta6", "ee_z", "ee_x"), np.linspace(1.0, 100.0, 6))


@pytest.mark.parametrize("seed,isolated", [(7, False), (11, True)])
@pytest.mark.slow
def test_small_amplitude_sinestream_matches_analytic_random_chain(seed, isolated):
    rng = np.random.default_rng(seed)
    spec = random_chain(rng, 4, isolated=isolated)
    q = tuple(float(v) for v in rng.uniform(-1.0, 1.0, size=4))
    lin = linearize(spec, q)
    outputs = (spec.joint_names[-1], "ee_z", "ee_x")
    _check(lin, outputs, np.linspace(1.0, 100.0, 10), amplitude_m=1e-6)


# --------------------------------------------------------------------------- cross-library


@pytest.mark.slow
def test_linear_sinestream_agrees_with_solve_ivp(paper):
    lin = linearize(paper)
    freq = np.array([4.0, 25.0])
    ours = sinestream(lin, freq, outputs=("theta6", "ee_z"), linear=True)
    theirs = solve_ivp_sinestream(
        lin, freq, outputs=("theta6", "ee_z"), method="Radau", rtol=1e-8, atol=1e-14
    )
    assert np.allclose(ours.response, theirs, rtol=1e-3, atol=0)


def test_chirp_and_profile_drive_the_simulation(paper):
    lin = linearize(paper.rigid())
    sim = Simulator(lin)
    chirp = sim.run(Chirp(1e-4, 1.0, 30.0, 0.5, ramp_s=0.05), 0.5, 5e-4, outputs=("ee_z",))
    road = Profile.from_road(np.linspace(0, 2.0, 81), 1e-3 * np.sin(np.linspace(0, 20, 81)), 4.0)
    ground = sim.run(road, 0.5, 5e-4, outputs=("ee_z", "z_s"))
    assert np.allclose(ground.outputs["z_s"], road(ground.time_s)[:, 0])
    for hist in (chirp, ground):
        assert np.all(np.isfinite(hist.outputs["ee_z"]))
        assert np.abs(hist.outputs["ee_z"]).max() > 0


def test_chain_points_follow_the_tool_jacobian(paper):
    lin = linearize(paper)
    dq = np.zeros(lin.n)
    dq[lin.free_names.index("theta2")] = 1e-6
    names, rest = chain_points(lin)
    _, moved = chain_points(lin, dq)
    assert names[-1] == "tool"
    assert np.allclose(rest[-1], lin.tool_position)
    assert np.allclose((moved[-1] - rest[-1]) / 1e-6, lin.tool_jacobian @ (dq / 1e-6), atol=1e-5)


# --------------------------------------------------------------------------- CLI, plots


@pytest.mark.slow
def test_verify_cli_json(capsys, tmp_path):
    plot = tmp_path / "verify.png"
    status = main(
        ["verify", "--rigid", "--points", "6", "--fmax", "40", "--json", "--plot", str(plot)]
    )
    assert status == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("frequencies", "max_rel_error", "max_phase_error_deg", "amplitude_m", "seconds"):
        assert key in doc
    assert doc["frequencies"] == 6
    assert doc["max_rel_error"] < MAG_TOL and doc["max_phase_error_deg"] < PHASE_TOL_DEG
    assert set(doc["outputs"]) == {"theta6", "ee_z"}
    assert plot.stat().st_size > 10_000


def test_verify_cli_rejects_bad_amplitude(capsys):
    assert main(["verify", "--amplitude", "-1", "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "--amplitude" in err and "Traceback" not in err


@pytest.mark.slow
def test_mode_shape_figures(paper, tmp_path):
    from platvib.analysis.modes import modes
    from platvib.plot import animate_mode, mode_shapes

    result = modes(linearize(paper))
    png, gif = tmp_path / "modes.png", tmp_path / "mode1.gif"
    mode_shapes(result, path=png)
    animate_mode(result, 0, gif, frames=6)
    assert png.stat().st_size > 10_000
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == 6


@pytest.mark.parametrize(
    ("flags", "flag"),
    [
        (["--max-step", "0"], "--max-step"),
        (["--max-step", "nan"], "--max-step"),
        (["--max-step", "-1"], "--max-step"),
        (["--max-step", "inf"], "--max-step"),
        (["--ramp-periods", "-1"], "--ramp-periods"),
        (["--ramp-periods", "nan"], "--ramp-periods"),
        (["--periods", "0"], "--periods"),
        (["--steps-per-period", "4"], "--steps-per-period"),
        (["--amplitude", "inf"], "--amplitude"),
        (["--amplitude", "nan"], "--amplitude"),
        (["--settle-tol", "0"], "--settle-tol"),
        (["--settle-tol", "1"], "--settle-tol"),
        (["--settle-tol", "nan"], "--settle-tol"),
        (["--threshold", "nan"], "--threshold"),
    ],
)
def test_verify_cli_rejects_each_bad_flag_in_one_line(capsys, flags, flag):
    assert main(["verify", "--no-plot", *flags]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert captured.out == ""
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"platvib verify: error: {flag}: ")
    for internal in ("max_step_s", "ramp_s", "duration_s", "steps_per_period", "step_s"):
        assert internal not in err


@pytest.mark.parametrize(
    ("flags", "names"),
    [
        # 1000 points up to 20 kHz: the total over all frequencies is beyond the budget
        (["--fmax", "2e4", "--points", "1000"], "--fmax/--points/--settle-tol"),
        # 100-200 kHz: the settling of one frequency is beyond one run's memory
        (["--fmin", "1e5", "--fmax", "2e5", "--points", "2"], "--fmax/--settle-tol"),
        # 1-2 mHz: --max-step sets millions of steps per period
        (["--fmin", "1e-3", "--fmax", "2e-3", "--points", "2"], "--fmin/--max-step"),
    ],
    ids=["total", "settling", "long-period"],
)
def test_verify_cli_refuses_a_step_plan_beyond_the_budget_before_simulating(
    capsys, monkeypatch, flags, names
):
    import platvib.apps.simulate

    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated although the plan is beyond the budget")

    monkeypatch.setattr(platvib.apps.simulate, "sinestream", no_simulation)
    monkeypatch.setattr(platvib.apps.simulate.Simulator, "run", no_simulation)
    assert main(["verify", "--rigid", "--no-plot", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"platvib verify: error: {names}: ")


def test_sinestream_step_plan_closed_form_and_as_simulated(paper):
    from platvib.apps.simulate import settling_time, sinestream_steps

    # 1 Hz at 2 ms: 32 * ceil(1 / 0.064) = 512 steps per period; 50 Hz: 32 per period
    pp, settle, steps = sinestream_steps(
        [1.0, 50.0], 2.5, steps_per_period=32, max_step_s=2e-3, ramp_periods=2.0
    )
    assert pp.tolist() == [512.0, 32.0]
    assert settle.tolist() == [3.0, 125.0]
    assert steps.tolist() == [(2 + 3 + 4) * 512.0, (2 + 125 + 4) * 32.0]
    lin = linearize(paper.rigid())
    sim = Simulator(lin)
    freq = np.array([3.0, 17.0])
    est = sinestream(lin, freq, outputs="ee_z", linear=True, simulator=sim)
    pp, settle, _ = sinestream_steps(freq, settling_time(sim, 1e-3))
    assert np.array_equal(settle, est.settling_periods)
    assert np.allclose(pp, 1.0 / (freq * est.step_s), rtol=1e-12, atol=0)


def test_sinestream_and_run_refuse_bad_steps_before_simulating(paper):
    from platvib.apps.simulate import MAX_RUN_BYTES
    from platvib.errors import ArgumentError

    lin = linearize(paper.rigid())
    sim = Simulator(lin)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ArgumentError, match="max_step_s"):
            sinestream(lin, [5.0], max_step_s=bad, simulator=sim)
    with pytest.raises(ArgumentError, match="ramp_periods"):
        sinestream(lin, [5.0], ramp_periods=math.nan, simulator=sim)
    with pytest.raises(ArgumentError, match="exceed 1e"):
        sinestream(lin, [5.0, 10.0], max_total_steps=1000, simulator=sim)
    cap = sim.max_steps(1)
    # the cap keeps a run's arrays under the budget at the measured ~430 B per step (n=6-7)
    assert 1e5 < cap and cap * 430 < MAX_RUN_BYTES
    with pytest.raises(ArgumentError, match="steps"):
        sim.run(Sine(1e-5, 5.0), (cap + 1) * 1e-3, 1e-3)


def test_mode_shapes_draw_a_top_view(paper):
    import matplotlib.pyplot as plt

    from platvib.analysis.modes import dominant_dofs, modes
    from platvib.plot import mode_shapes

    result = modes(linearize(paper))
    fig = mode_shapes(result, indices=[0, 1, 2])
    try:
        shown = [ax for ax in fig.axes if ax.get_visible()]
        side = [ax for ax in shown if ax.get_title().endswith("side view (x-z)")]
        top = [ax for ax in shown if ax.get_title().endswith("top view (x-y)")]
        front = [ax for ax in shown if ax.get_title().endswith("front view (y-z)")]
        assert len(side) == len(top) == len(front) == 3 and len(shown) == 9
        assert all(ax.get_ylabel() == "y [m]" for ax in top)
        # mode 3 (theta1) swings the arm in y: the top view shows it
        dom = dominant_dofs(result)
        assert result.linear.free_names[dom[2]] == "theta1"
        lines = [ln for ln in top[2].get_lines() if ln.get_marker() == "o"]
        rest, moved = (np.asarray(ln.get_ydata()) for ln in lines[:2])
        assert np.abs(moved - rest).max() > 0.01
    finally:
        plt.close(fig)


@pytest.mark.slow
def test_verify_progress_lines_follow_the_work_and_stay_off_json(capsys):
    """Issue 12: verify reports progress on stderr in text mode, never with --json."""
    import io

    from platvib.cli.verify import Progress

    out = io.StringIO()
    progress = Progress(work=[1.0, 1.0, 2.0], interval_s=0.0, stream=out)
    for done, f_hz in enumerate((1.0, 2.0, 3.0), start=1):
        progress(done, 3, f_hz)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2  # the last frequency is not announced: the result follows
    assert lines[0].startswith("verify: 1/3 frequencies (up to 1 Hz)")
    assert main(["verify", "--rigid", "--points", "3", "--fmax", "20", "--json", "--no-plot"]) == 0
    assert "verify:" not in capsys.readouterr().err
