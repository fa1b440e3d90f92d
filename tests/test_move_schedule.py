"""The scheduled shaper (the arm moving during the drive) and the drive simulator with the
arm moving: reduction to the fixed shaper, agreement with the moving-arm simulator, and the
scheduled residual against the fixed shaper's in the nonlinear simulator."""

from __future__ import annotations

import numpy as np
import pytest

from platvib.analysis.linear import linearize
from platvib.apps.move.plan import shaped_modes, system_for
from platvib.apps.move.profiles import Profile, rest_to_rest, shaped
from platvib.apps.move.schedule import compare_drives, scheduled_profile
from platvib.apps.move.shapers import design
from platvib.apps.simulate import Simulator
from platvib.apps.simulate.drive import simulate_drive
from platvib.apps.simulate.moving import JointTrajectory, MovingArm
from platvib.model.spec import load_model


@pytest.mark.parametrize("jerk", [None, 20.0])
def test_same_start_and_end_pose_gives_the_fixed_shaper_exactly(jerk):
    spec = load_model("paper")
    prof = rest_to_rest(0.5, 0.5, 1.0, jerk)
    shaper = design("zvd", shaped_modes(system_for(linearize(spec), "x"), prof))
    sched = scheduled_profile(prof, lambda t: shaper)
    ref = shaped(prof, shaper.times_s, shaper.amplitudes)
    t = np.linspace(0.0, ref.duration + 0.1, 20001)
    assert abs(sched.profile.duration - ref.duration) <= 1e-12
    assert np.abs(sched.profile.at(t) - ref.at(t)).max() <= 1e-12
    v, x = sched.profile.integrals()
    assert abs(v[-1]) <= 1e-12 and abs(x[-1] - 0.5) <= 1e-12


def test_different_shapers_per_edge_keep_rest_to_rest_and_the_distance():
    """Two ZV shapers of different periods on the edges: the move still ends at rest after
    0.5 m (exact integrals of the piecewise-linear result), within the unshaped peak."""
    prof = rest_to_rest(0.5, 0.5, 1.0)
    s1 = design("zv", [_mode(10.0)])
    s2 = design("zv", [_mode(6.0)])
    sched = scheduled_profile(prof, lambda t: s1 if t < 0.9 else s2)
    v, x = sched.profile.integrals()
    assert abs(v[-1]) <= 1e-12 and abs(x[-1] - 0.5) <= 1e-12
    assert np.abs(sched.profile.acceleration).max() <= 1.0 + 1e-12
    assert sched.profile.acceleration[-1] == 0.0


def _mode(f):
    from platvib.apps.move.shapers import Mode

    return Mode(frequency_hz=f, zeta=0.02)


@pytest.mark.slow
def test_drive_with_the_arm_moving_and_the_platform_still_matches_the_moving_arm_simulator():
    """The drive simulator (planar-base model, its own feedforward) against MovingArm (the
    Simulator's model) integrated here: the deviations from the reference agree."""
    from scipy.integrate import solve_ivp

    from platvib.analysis.statespace import first_order

    spec = load_model("paper")
    q0 = spec.configurations["default"]
    q1 = tuple(v + d for v, d in zip(q0, (0.3, 0.4, -0.3, 0.2, 0.0, 0.1)))
    lin = linearize(spec, list(q0))
    traj = JointTrajectory(q0, q1, 0.25)
    t = np.linspace(0.0, 0.35, 36)
    still = Profile(np.array([0.0, 0.35]), np.zeros(2))
    drive = simulate_drive(lin, "x", still, t, trajectory=traj, rtol=1e-8, atol=1e-12)
    arm = MovingArm(Simulator(lin), traj)
    n = arm.n

    def rhs(time, z):
        ref = arm.reference(np.array([time]))
        return np.concatenate([z[n:], arm.acceleration(z, np.zeros(3), ref, 0)])

    jac = first_order(lin.M, lin.C, lin.K)
    sol = solve_ivp(rhs, (0.0, 0.35), np.zeros(2 * n), method="BDF", t_eval=t, rtol=1e-8,
                    atol=1e-12, jac=jac)  # fmt: skip
    assert sol.success
    scale = np.abs(sol.y[:n]).max(axis=1)
    assert scale.max() > 1e-6  # the arm's motion does deflect the structure
    err = np.abs(drive.free_deviation - sol.y[:n]).max(axis=1)
    assert np.all(err <= 1e-6 * scale.max()), err / scale.max()  # measured 3.3e-8 (2 ms steps)


@pytest.mark.slow
def test_scheduled_shaper_residual_is_under_5_percent_of_the_unshaped_arm_stretching():
    """folded (lowest dominant mode 14.5 Hz) to default (9.4 Hz) during a 0.5 m drive: the
    scheduled ZVD under 5 % of the unshaped residual; the fixed one (start pose) above it."""
    spec = load_model("paper")
    prof = rest_to_rest(0.5, 0.5, 1.0)
    q0, q1 = spec.configurations["folded"], spec.configurations["default"]
    out = compare_drives(spec, q0, q1, "x", prof, "zvd", tail_s=0.5)
    top = out["unshaped"]["residual"].max()
    assert out["scheduled"]["residual"].max() <= 0.05 * top
    assert out["fixed"]["residual"].max() > 0.05 * top


@pytest.mark.slow
@pytest.mark.parametrize(
    "start, end, fixed_fails",
    [
        ("folded", "default", True),
        ("home", "folded", True),
        ("default", "home", False),
        ("default", "folded", False),
    ],
)
def test_scheduled_shaper_drive_residual_is_under_5_percent_of_the_unshaped(
    start, end, fixed_fails
):
    """The drive residual (the deviation minus the arm moving alone's, the vibration the
    platform's motion causes): the scheduled ZVD under 5 % of the unshaped one's on the four
    paths of the move guide's table, each drive measured from its own end; the fixed one
    (start pose) above 5 % where the modes the drive excites move most (measured: scheduled
    0.008, 0.08, 0.10, 0.08 %; fixed 9.3, 19, 0.07, 0.47 %); and the arm-alone run is the part
    subtracted: the total residual of the scheduled drive is within the sum of the two."""
    spec = load_model("paper")
    prof = rest_to_rest(0.5, 0.5, 1.0)
    q0, q1 = spec.configurations[start], spec.configurations[end]
    out = compare_drives(spec, q0, q1, "x", prof, "zvd", tail_s=1.0)
    top = out["unshaped"]["drive_residual"].max()
    assert out["scheduled"]["drive_residual"].max() <= 0.05 * top
    assert (out["fixed"]["drive_residual"].max() > 0.05 * top) == fixed_fails
    total = out["scheduled"]["residual"]
    assert np.all(total <= out["scheduled"]["drive_residual"] + out["arm_only"]["residual"])


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--move-to", "default", "--shaper", "none"], "--shaper"),
        (["--move-to", "1,2"], "--move-to"),
        (["--move-to", "default", "--samples", "3"], "--move-to"),
    ],
)
def test_move_to_bad_input_one_line_exit_2(capsys, argv, field):
    from platvib.cli.main import main

    status = main(["move", "--distance", "0.5", "--vmax", "0.5", "--amax", "1", *argv])
    out, err = capsys.readouterr()
    assert status == 2 and out == "" and err.count("\n") == 1 and field in err


@pytest.mark.slow
def test_move_to_json_reports_the_drive_residual_beside_the_total(capsys):
    """``platvib move --move-to --json``: the drive's part of each residual (the arm moving
    alone subtracted) under ``scheduled`` and ``fixed_shaper_*``, its ratio the scheduled
    drive residual over the unshaped one's, and the scheduled ZVD under 5 % of it."""
    import json

    from platvib.cli.main import main

    argv = ["move", "paper", "--config", "folded", "--distance", "0.5", "--vmax", "0.5"]
    argv += ["--amax", "1", "--shaper", "zvd", "--move-to", "default", "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    sc = doc["scheduled"]
    unshaped = max(doc["unshaped_drive_residual"].values())
    assert sc["drive_residual_ratio"] == pytest.approx(
        max(sc["drive_residual"].values()) / unshaped
    )
    assert sc["drive_residual_ratio"] <= 0.05
    fixed = max(doc["fixed_shaper_drive_residual"].values()) / unshaped
    assert doc["fixed_shaper_drive_residual_ratio"] == pytest.approx(fixed)
    assert fixed > 0.05


@pytest.mark.slow
def test_with_the_arm_still_each_drive_residual_is_the_linear_moves_from_its_own_end():
    """Start pose = end pose: each drive's residual is the move's residual of plan_move (the
    exact peak of the linear response after that profile's own end, not the simulator) within
    2 % of the unshaped one (the small-amplitude agreement of the nonlinear simulator), the
    unshaped drive's to 2 % of itself: it ends first and is measured from its own end, not
    the shaped drive's (0.5 s of decay later: measured so, it was 13x too small)."""
    from platvib.apps.move import plan_move

    spec = load_model("paper")
    q = spec.configurations["default"]
    prof = rest_to_rest(0.5, 0.5, 1.0)
    out = compare_drives(spec, q, q, "x", prof, "zvd", tail_s=1.0)
    lin = linearize(spec, q)
    top = None
    for label, shaper in (("unshaped", "none"), ("fixed", "zvd")):
        own = plan_move(lin, "x", distance=0.5, vmax=0.5, amax=1.0, shaper=shaper,
                        compare_jerk_limited=False)  # fmt: skip
        assert out[label]["end_s"] == pytest.approx(own.move_time_s, abs=1e-12)
        want = float(np.max(own.residual))
        top = want if top is None else top  # the shaped one's remainder: 2 % of the unshaped
        assert out[label]["residual"].max() == pytest.approx(want, rel=0.02, abs=0.02 * top)
    assert out["unshaped"]["end_s"] < out["fixed"]["end_s"]
