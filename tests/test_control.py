"""Active isolation (issue 15): closed forms first, then consistency, then the workspace."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from platvib.analysis.excitation import iso8608
from platvib.analysis.frf import frf
from platvib.analysis.linear import linearize
from platvib.apps.control import (
    ActivePlant,
    ControlSettings,
    Weights,
    evaluate_workspace,
    h2_rms,
    lqg,
    lqr_gain,
    pareto,
    passive_controller,
    skyhook,
)
from platvib.apps.control.designs import passive_references
from platvib.apps.control.evaluate import core_loop, figures, frequency_response, shaped_loop
from platvib.apps.control.plant import floor_filter
from platvib.errors import ArgumentError, SpecError
from platvib.model.actuator import Actuator
from platvib.model.spec import load_model, parse_model

IDEAL = Actuator(bandwidth=math.inf)


def _negligible_arm(spec, scale=1e-9):
    """The model with arm masses and inertias scaled to nothing, no gravity."""
    links = tuple(
        dataclasses.replace(
            link, mass=link.mass * scale, inertia=tuple(v * scale for v in link.inertia)
        )
        for link in spec.links
    )
    return dataclasses.replace(spec, links=links, gravity=0.0)


def test_ideal_skyhook_on_a_platform_with_a_negligible_arm_is_the_closed_form():
    spec = _negligible_arm(load_model("paper"))
    lin = linearize(spec)
    plant = ActivePlant.from_linear(lin, IDEAL)
    i_s = lin.dof_names.index("z_s")
    m = lin.M_full[i_s, i_s]
    k = spec.isolator.stiffness
    c = lin.C[lin.free_names.index("z_s"), lin.free_names.index("z_s")]
    c_sky = 4000.0
    freq = np.geomspace(0.3, 80.0, 60)
    w = 2 * np.pi * freq
    t_sim = frequency_response(core_loop(plant, skyhook(plant, c_sky)), ["tool"], freq)[0]
    t_ref = (k + 1j * w * c) / (k - m * w**2 + 1j * w * (c + c_sky))
    assert np.max(np.abs(t_sim - t_ref) / np.abs(t_ref)) < 1e-6


def test_lqr_of_a_one_dof_oscillator_is_the_analytic_riccati_solution():
    mass, k, c, q1, q2, r = 2.0, 50.0, 1.5, 30.0, 4.0, 0.2
    a = np.array([[0.0, 1.0], [-k / mass, -c / mass]])
    b = np.array([[0.0], [1.0 / mass]])
    gain = lqr_gain(a, b, np.diag([q1, q2]), np.array([[r]]))
    alpha, beta, damp = k / mass, 1.0 / mass, c / mass
    p2 = r / beta**2 * (-alpha + math.sqrt(alpha**2 + beta**2 * q1 / r))
    p3 = r / beta**2 * (-damp + math.sqrt(damp**2 + beta**2 * (2 * p2 + q2) / r))
    expected = beta / r * np.array([p2, p3])
    assert np.allclose(gain[0], expected, rtol=1e-9, atol=0)


@pytest.fixture(scope="module")
def tyre_plant():
    spec = load_model("paper").with_isolator(tyre_stiffness=8.0e5)
    return ActivePlant.from_linear(linearize(spec), Actuator())


def test_wheel_hop_invariant_point_holds_for_every_controller(tyre_plant):
    lin = tyre_plant.lin
    iso = lin.spec.isolator
    i_s = lin.dof_names.index("z_s")
    m_sprung = lin.M_full[i_s, i_s]
    f_hop = math.sqrt(iso.tyre_stiffness / iso.unsprung_mass) / (2 * math.pi)
    shaped = tyre_plant.shaped(iso8608("C", 2.0))
    controllers = [
        passive_controller(1),
        skyhook(tyre_plant, 6000.0),
        lqg(shaped, Weights(force=0.05)),
        lqg(shaped, Weights(force=1.0, objective="acceleration")),
    ]
    expected = iso.tyre_stiffness / m_sprung
    for ctrl in controllers:
        resp = frequency_response(core_loop(tyre_plant, ctrl), ["sprung_com_acc"], [f_hop])
        assert abs(resp[0, 0] - expected) / expected < 1e-8, ctrl.name
        # away from the invariant point the controllers do differ
        off = frequency_response(core_loop(tyre_plant, ctrl), ["sprung_com_acc"], [2 * f_hop])
        assert abs(off[0, 0] - expected) / expected > 1e-3


def _frequency_integral(loop, name, velocity_psd, f_lo=1e-9, f_hi=1e6, points=300_001):
    """``sum_i int |H_i|^2 G_i df`` by Simpson on a log grid (independent of Lyapunov).

    From 1e-9 Hz: sensor noise reaches the tool with a flat PSD down to DC (the LQG's
    estimate drifts), and 0-1e-3 Hz holds ~1e-3 of the variance.
    """
    from scipy.integrate import simpson

    freq = np.geomspace(f_lo, f_hi, points)
    c, d = loop.rows([name])
    lam, vec = np.linalg.eig(loop.A)  # modal form: H = C V (s - lam)^-1 V^-1 B + D
    cv = (c @ vec)[0]
    vb = np.linalg.solve(vec, loop.B)
    g = np.concatenate([[velocity_psd], loop.noise**2])
    integrand = np.empty(points)
    for sl in np.array_split(np.arange(points), 30):
        s = 2j * np.pi * freq[sl]
        h = np.einsum("k,kf,ki->if", cv, 1.0 / (s[None, :] - lam[:, None]), vb) + d[0][:, None]
        integrand[sl] = (np.abs(h) ** 2 * g[:, None]).sum(axis=0) * freq[sl]  # df = f dln f
    return simpson(integrand, x=np.log(freq))


@pytest.mark.parametrize("kind", ["passive", "skyhook", "lqr"])
@pytest.mark.slow
def test_lyapunov_rms_equals_the_frequency_domain_integral(kind):
    lin = linearize(load_model("paper"))
    plant = ActivePlant.from_linear(lin)
    shaped = plant.shaped(iso8608("C", 1.5))
    ctrl = {
        "passive": passive_controller(1),
        "skyhook": skyhook(plant, 5000.0),
        "lqr": lqg(shaped, Weights(force=0.1)),
    }[kind]
    loop = shaped_loop(shaped, ctrl)
    for name in ("tool", "tool_acc", "force:0", "stroke:0"):
        if kind == "passive" and name == "force:0":
            continue
        rms = h2_rms(loop, [name], shaped.velocity_psd)[0]
        integral = _frequency_integral(loop, name, shaped.velocity_psd)
        assert abs(rms**2 - integral) / integral < 1e-6, name


@pytest.mark.slow
def test_passive_h2_rms_matches_the_frf_of_the_analysis_layer_on_the_iso_floor():
    """The plant's passive tool RMS against ``analysis.frf`` x band filter x ISO 8608 PSD."""
    lin = linearize(load_model("paper"))
    psd = iso8608("B", 2.0)
    shaped = ActivePlant.from_linear(lin).shaped(psd)
    rms = h2_rms(shaped_loop(shaped, passive_controller(1)), ["tool"], shaped.velocity_psd)[0]
    freq = np.geomspace(1e-3, 1e4, 70_001)
    h = frf(lin, ["ee_z"], freq).response[0]
    ag, bg, eg = floor_filter()
    s = 2j * np.pi * freq
    # x = W(s)/s w: the filter's transfer to x per unit w, times s (w = s x_iso)
    wf = np.array([eg[0] @ np.linalg.solve(si * np.eye(4) - ag, bg[:, 0]) for si in s]) * s
    from scipy.integrate import simpson

    integral = simpson(np.abs(h * wf) ** 2 * psd(freq) * freq, x=np.log(freq))
    assert abs(rms**2 - integral) / integral < 1e-6


def test_actuator_table_is_read_and_validated():
    import tomllib

    from platvib.model.spec import resolve_model_path

    text = (
        resolve_model_path("paper")
        .read_text()
        .replace(
            "damping_ratio = 0.2\n",
            "damping_ratio = 0.2\n\n[isolator.actuator]\nforce_limit = 800.0\n"
            "bandwidth = 30.0\nsample_rate = 500.0\n",
            1,
        )
    )

    def parse(t):
        return parse_model(tomllib.loads(t), source="act.toml")

    assert parse(text).isolator.actuator == Actuator(
        force_limit=800.0, bandwidth=30.0, sample_rate=500.0
    )
    assert load_model("paper").isolator.actuator is None
    with pytest.raises(SpecError, match="unknown key"):
        parse(text.replace("force_limit = 800.0", "force = 800.0"))
    with pytest.raises(SpecError, match="half the sample rate"):
        parse(text.replace("bandwidth = 30.0", "bandwidth = 300.0"))
    with pytest.raises(SpecError, match="> 0"):
        parse(text.replace("force_limit = 800.0", "force_limit = -1.0"))


@pytest.fixture(scope="module")
def paper_workspace():
    """LQG and skyhook over 100 sampled configurations, one passive baseline for both."""
    from platvib.apps.control.workspace import best_passive
    from platvib.apps.isolation import sample_configurations

    spec = load_model("paper")
    configs = [("default", spec.configuration("default"))] + sample_configurations(spec, 99)
    settings = ControlSettings(controller="lqr")
    passive = best_passive(spec, configs, settings)
    out = {}
    for kind in ("lqr", "skyhook"):
        out[kind] = evaluate_workspace(
            spec, dataclasses.replace(settings, controller=kind), configs, passive=passive
        )
    return out


@pytest.mark.parametrize("kind", ["lqr", "skyhook"])
@pytest.mark.slow
def test_built_in_model_stable_everywhere_and_quieter_than_the_best_passive(paper_workspace, kind):
    res = paper_workspace[kind]
    assert len(res.names) == 100
    assert res.closed_loop_stable
    assert res.worst().tool_rms_m < res.passive_worst().tool_rms_m
    doc = res.to_dict()
    for key in ("worst", "passive_worst"):
        assert set(doc[key]) == {"tool_rms_m", "tool_acc_rms_m_s2", "force_rms_n", "stroke_rms_m"}
    assert doc["configurations"] == 100 and doc["closed_loop_stable"] is True
    sampled = res.sampled_worst()  # the 1 kHz implementation: stable, close to the design
    assert sampled is not None
    assert abs(sampled.tool_rms_m / res.worst().tool_rms_m - 1) < 0.3


def test_pareto_front_is_monotone_on_the_built_in_model():
    front = pareto(load_model("paper"), weights=np.geomspace(1e-3, 1e2, 12))
    assert front.monotone()
    assert front.tool_rms_m.max() < front.passive_tool_rms_m


def test_passive_references_are_the_passive_loop():
    shaped = ActivePlant.from_linear(linearize(load_model("paper"))).shaped(iso8608("C", 1.0))
    ref = passive_references(shaped)
    loop = shaped_loop(shaped, passive_controller(1))
    assert ref["tool"] == pytest.approx(h2_rms(loop, ["tool"], shaped.velocity_psd)[0], rel=1e-12)
    assert ref["force"] > 0 and ref["stroke"] > 0


@pytest.fixture(scope="module")
def design_point():
    lin = linearize(load_model("paper"))
    plant = ActivePlant.from_linear(lin)
    shaped = plant.shaped(iso8608("C", 1.0))
    return plant, shaped, lqg(shaped, Weights(force=1.0))


@pytest.mark.slow
def test_nonlinear_closed_loop_matches_the_linear_one_at_small_amplitude(design_point):
    from platvib.apps.control.timedomain import simulate_closed_loop

    _, shaped, ctrl = design_point
    nonlinear = simulate_closed_loop(shaped, ctrl, 3.0, seed=3, settle_s=1.0)
    linear = simulate_closed_loop(shaped, ctrl, 3.0, seed=3, settle_s=1.0, linear=True)
    for key in ("tool_rms_m", "force_rms_n", "stroke_rms_m"):
        a, b = getattr(nonlinear.figures, key), getattr(linear.figures, key)
        assert abs(a - b) / b < 0.01, key
    assert nonlinear.saturated_fraction == 0 and not nonlinear.warnings


@pytest.mark.slow
def test_time_domain_rms_matches_the_sampled_loop_prediction_within_5_percent(design_point):
    """150 s of the closed loop on the floor: the RMS estimate's spread is ~3 % (measured
    over 8 seeds of 40 s: 5.5 %), the issue's limit 5 %."""
    from platvib.apps.control.timedomain import sampled_figures, simulate_closed_loop

    _, shaped, ctrl = design_point
    predicted = sampled_figures(shaped, ctrl)
    sim = simulate_closed_loop(shaped, ctrl, 150.0, seed=0, linear=True, predicted=predicted)
    assert abs(sim.figures.tool_rms_m / predicted.tool_rms_m - 1) < 0.05
    assert abs(sim.figures.force_rms_n / predicted.force_rms_n - 1) < 0.05


def test_saturation_is_reported(design_point):
    from platvib.apps.control.timedomain import simulate_closed_loop

    plant, _, _ = design_point
    weak = ActivePlant.from_linear(plant.lin, Actuator(force_limit=50.0))
    shaped = weak.shaped(iso8608("C", 1.0))
    sim = simulate_closed_loop(shaped, lqg(shaped, Weights(force=1.0)), 2.0, linear=True)
    assert sim.saturated_fraction > 0.05
    assert any("saturated" in w for w in sim.warnings)


def test_control_cli_json_has_the_binding_keys(capsys):
    import json

    from platvib.cli import main

    assert main(["control", "--samples", "3", "--controller", "skyhook", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in (
        "controller",
        "configurations",
        "closed_loop_stable",
        "worst",
        "passive_worst",
        "frequency_hz",
        "transmissibility",
        "transmissibility_passive",
        "warnings",
    ):
        assert key in doc, key
    assert doc["configurations"] == 3 and doc["controller"] == "skyhook"
    assert len(doc["transmissibility"]) == len(doc["frequency_hz"])


def test_control_cli_refuses_a_model_without_isolator_in_one_line(capsys):
    from platvib.cli import main

    assert main(["control", "--rigid"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "isolator" in err[0]


def test_wheel_hop_invariant_point_holds_for_the_semi_active_damper(tyre_plant):
    """The clipped skyhook is not linear: the first harmonic of a steady sine response."""
    from platvib.apps.control import ClippedSkyhook
    from platvib.apps.control.timedomain import simulate_closed_loop
    from platvib.apps.simulate import Sine

    lin = tyre_plant.lin
    iso = lin.spec.isolator
    m_sprung = lin.M_full[lin.dof_names.index("z_s"), lin.dof_names.index("z_s")]
    f_hop = math.sqrt(iso.tyre_stiffness / iso.unsprung_mass) / (2 * math.pi)
    shaped = tyre_plant.shaped(iso8608("C", 1.0))
    law = ClippedSkyhook(6000.0, 200.0, 20000.0)
    ground = Sine(1e-3, f_hop, ramp_s=0.2)
    sim = simulate_closed_loop(shaped, law, 3.0, linear=True, ground=ground)
    acc = sim.signal(tyre_plant, "sprung_com_acc")
    t = sim.time_s
    periods = int((t[-1] - 1.5) * f_hop)
    keep = t >= t[-1] - periods / f_hop  # whole periods at the end
    basis = np.exp(-2j * np.pi * f_hop * t[keep])
    first = 2 * np.mean(acc[keep] * basis)
    x1 = 2 * np.mean(sim.ground_state[keep, 0] * basis)
    expected = iso.tyre_stiffness / m_sprung
    # the actuator lag and the 1 kHz sampling do not matter: the invariant point holds for
    # any force between the bodies; the DFT over whole periods of a sampled record: ~1e-4
    assert abs(first / x1 - expected) / expected < 2e-3
    # a semi-active force was applied
    assert np.abs(sim.force_n).max() > 1.0


@pytest.mark.slow
def test_moving_arm_at_a_fixed_reference_is_the_fixed_pose_nonlinear_record(design_point):
    from platvib.apps.control.motion import simulate_moving_arm
    from platvib.apps.control.timedomain import simulate_closed_loop

    plant, shaped, ctrl = design_point
    spec = plant.lin.spec
    q0 = np.array(spec.configuration("default"))
    still = simulate_moving_arm(spec, ControlSettings(), q0, q0, 2.0, knots=3, seed=4)
    fixed = simulate_closed_loop(shaped, ctrl, 2.0, seed=4)
    assert not fixed.linear and not still.linear
    assert np.allclose(still.tool_total_m, fixed.tool_m, rtol=0, atol=1e-12)
    assert np.allclose(still.simulation.tool_m, fixed.tool_m, rtol=0, atol=1e-12)
    assert np.allclose(still.simulation.force_n, fixed.force_n, rtol=1e-8, atol=1e-8)


@pytest.fixture(scope="module")
def moving_path(design_point):
    spec = design_point[0].lin.spec
    q0 = np.array(spec.configuration("default"))
    q1 = q0.copy()
    q1[2] -= 0.5  # theta3 and theta4: the tool travels 0.22 m
    q1[3] += 0.25
    return spec, q0, q1


@pytest.mark.slow
def test_moving_arm_nonlinear_record_matches_the_frozen_time_linear_one(moving_path):
    """Slow motion, small floor: the vibration of the nonlinear moving arm (the run minus
    the same run on a still floor) is the frozen-time linear record's on the same floor."""
    from platvib.apps.control.motion import simulate_moving_arm

    spec, q0, q1 = moving_path
    args = (spec, ControlSettings(), q0, q1, 12.0)
    nonlinear = simulate_moving_arm(*args, knots=8, seed=1)
    linear = simulate_moving_arm(*args, knots=8, seed=1, linear=True)
    for key in ("tool_rms_m", "force_rms_n", "stroke_rms_m"):
        a, b = getattr(nonlinear.simulation.figures, key), getattr(linear.simulation.figures, key)
        assert abs(a / b - 1) < 0.01, key
    doc = nonlinear.to_dict()
    assert doc["rigid_tool_travel_m"] > 0.1
    # the arm's inertial forces move the tool on a still floor too (removed from the RMS)
    assert doc["motion_induced_peak_m"] > 1e-7
    assert len(set(np.round(nonlinear.predicted_tool_rms_m, 12))) == 8  # a plant per knot


@pytest.mark.slow
def test_moving_arm_rms_matches_the_linear_prediction_along_the_path(moving_path):
    """240 s of the frozen-time loop along the path against the time average of the
    frozen-pose sampled-loop RMS^2: the RMS estimate's spread is ~2 % (measured over six
    seeds of 120 s: 2.8 %), the issue's limit 5 %."""
    from platvib.apps.control.motion import simulate_moving_arm

    spec, q0, q1 = moving_path
    rec = simulate_moving_arm(spec, ControlSettings(), q0, q1, 240.0, knots=10, linear=True)
    assert abs(rec.to_dict()["tool_rms_over_predicted"] - 1) < 0.05
    assert abs(rec.simulation.figures.force_rms_n / rec.predicted.force_rms_n - 1) < 0.05


@pytest.mark.slow
def test_moving_arm_follows_the_grid_schedule(moving_path):
    from platvib.apps.control.motion import simulate_moving_arm

    spec, q0, _ = moving_path
    q1 = q0.copy()
    q1[2] -= 1.0
    moving = simulate_moving_arm(spec, ControlSettings(schedule="grid"), q0, q1, 2.0, knots=4)
    assert np.ptp(moving.knot_q[:, 2]) > 0.5
    assert np.all(np.isfinite(moving.simulation.tool_m))
    assert moving.predicted is not None


@pytest.mark.slow
def test_observer_schedule_runs_the_stiffness_observer_in_the_loop(moving_path):
    """The EKF of apps.estimation on the probe torque and the noisy encoder, while the floor
    shakes the arm: it follows the frequency it converges to (its noise-free 1-DOF fit at
    each configuration) as theta3 moves; measured worst error 10.5 % (linear, lagging the
    motion by about a segment), 2.9 % at a fixed pose."""
    from platvib.apps.control.motion import simulate_moving_arm

    spec, q0, _ = moving_path
    q1 = q0.copy()
    q1[2] -= 1.0
    rec = simulate_moving_arm(
        spec, ControlSettings(schedule="observer"), q0, q1, 12.0, knots=6, linear=True
    )
    obs = rec.to_dict()["observer"]
    est = [r["estimate_hz"] for r in obs["segments"]]
    truth = [r["converged_value_at_start_hz"] for r in obs["segments"]]
    assert est[0] is None  # warming up: the design point's controller
    assert est[-1] is not None and obs["problem"] is None
    assert obs["worst_relative_error"] < 0.15
    assert truth[-1] / truth[2] > 1.4 and est[-1] / est[2] > 1.3  # it follows the change


@pytest.mark.slow
def test_control_cli_simulates_the_moving_arm(capsys):
    import json

    from platvib.cli import main

    args = ["control", "--simulate", "1.5", "--move-to", "0.3,-1.0,0.7,-0.35,1.1,0.4", "--json"]
    assert main(args) == 0
    sim = json.loads(capsys.readouterr().out)["simulation"]
    assert sim["moving_arm"] and sim["simulation"] == "nonlinear"
    assert sim["rigid_tool_travel_m"] > 0.1 and sim["predicted"]["tool_rms_m"] > 0


def test_semi_active_linearisation_of_a_fixed_damper_is_that_damper(design_point):
    """c_min = c_max: the clipped law is a plain damper, its linearisation exact."""
    from platvib.apps.control import ClippedSkyhook
    from platvib.apps.control.semiactive import damper_moments, equivalent_damper

    plant, shaped, _ = design_point
    c = 1500.0
    eq = equivalent_damper(shaped, ClippedSkyhook(4000.0, c, c))
    assert np.allclose(eq.gains, [[0.0, c]], rtol=0, atol=1e-9 * c) and eq.converged
    cov = np.array([[2.0, 0.7], [0.7, 1.3]])
    cross, g2 = damper_moments(ClippedSkyhook(4000.0, c, c), cov)
    assert np.allclose(cross, c * cov[:, 1], rtol=1e-12)
    assert g2 == pytest.approx(c * c * cov[1, 1], rel=1e-12)


@pytest.mark.slow
def test_semi_active_linearisation_matches_the_time_domain(design_point):
    """The statistically linearised clipped skyhook against a 120 s record of the clipped law:
    within three standard errors of the record's mean square (batch means over 10 windows)."""
    from platvib.apps.control import ClippedSkyhook
    from platvib.apps.control.semiactive import equivalent_damper
    from platvib.apps.control.timedomain import simulate_closed_loop

    _, shaped, _ = design_point
    law = ClippedSkyhook(8000.0, 200.0, 6000.0)
    eq = equivalent_damper(shaped, law)
    sim = simulate_closed_loop(shaped, law, 121.0, seed=5, linear=True, settle_s=1.0)
    tool = sim.tool_m[sim.time_s >= 1.0]
    tool = tool - tool.mean()
    ms = np.mean(tool**2)
    batches = np.array([np.mean(b**2) for b in np.array_split(tool, 10)])
    se = batches.std(ddof=1) / np.sqrt(batches.size)
    assert abs(eq.figures.tool_rms_m**2 - ms) < 3 * se
    assert se / ms < 0.06  # the check has teeth: a 3 se band of about +-9 % in RMS
    # the force: the lower and upper estimates bracket the record's
    assert eq.force_rms_lower_n < sim.figures.force_rms_n < eq.figures.force_rms_n


def test_rocking_platform_takes_one_actuator_per_mount():
    """Four mounts, four actuators: with a negligible arm on symmetric mounts the in-phase
    floor drives heave alone, and the skyhook shared over the mounts is the 1-DOF closed
    form; on the full model the LQG is stable and beats the passive loop; the moving-arm
    simulator (nonlinear mount springs) at a fixed reference is the fixed-pose one."""
    from platvib.apps.control.motion import simulate_moving_arm
    from platvib.apps.control.timedomain import simulate_closed_loop
    from platvib.model.platform import rocking

    corners = [(sx * 0.4, sy * 0.3, -0.15) for sx in (1, -1) for sy in (1, -1)]
    spec = rocking(_negligible_arm(load_model("paper")), corners)
    lin = linearize(spec)
    plant = ActivePlant.from_linear(lin, IDEAL)
    assert plant.m == 4
    i = lin.free_names.index("z_s")
    m = lin.M_full[lin.dof_names.index("z_s"), lin.dof_names.index("z_s")]
    k, c, c_sky = lin.K[i, i], lin.C[i, i], 4000.0
    freq = np.geomspace(0.3, 80.0, 40)
    w = 2 * np.pi * freq
    t_sim = frequency_response(core_loop(plant, skyhook(plant, c_sky)), ["tool"], freq)[0]
    t_ref = (k + 1j * w * c) / (k - m * w**2 + 1j * w * (c + c_sky))
    assert np.max(np.abs(t_sim - t_ref) / np.abs(t_ref)) < 1e-6

    full = rocking(load_model("paper"), corners)
    core = ActivePlant.from_linear(linearize(full))
    shaped = core.shaped(iso8608("C", 1.0))
    ctrl = lqg(shaped, Weights(force=1.0))
    ok, fig = figures(shaped, ctrl)
    passive = figures(shaped, passive_controller(4))[1]
    assert ok and fig.tool_rms_m < 0.7 * passive.tool_rms_m
    q0 = np.array(full.configuration("default"))
    still = simulate_moving_arm(full, ControlSettings(), q0, q0, 0.6, knots=2, seed=2)
    fixed = simulate_closed_loop(shaped, ctrl, 0.6, seed=2)
    assert np.allclose(still.tool_total_m, fixed.tool_m, rtol=0, atol=1e-12)


@pytest.mark.parametrize("weight", [1.0, 0.01])
def test_discrete_lqg_is_optimal_for_the_sampled_cost(design_point, weight):
    """dlqr + the current estimator on the sampled plant (with the lag) minimise the LQG
    cost at the samples over every controller reading the same samples: the Tustin
    implementation of the continuous design cannot do better; it recovers the tool RMS."""
    from platvib.apps.control.designs import passive_references
    from platvib.apps.control.discrete import dlqg, sampled_cost
    from platvib.apps.control.timedomain import sampled_figures

    _, shaped, _ = design_point
    ref = passive_references(shaped)
    w = Weights(force=weight)
    cont, disc = lqg(shaped, w, ref), dlqg(shaped, w, ref)
    j_cont, j_disc = sampled_cost(shaped, cont, w, ref), sampled_cost(shaped, disc, w, ref)
    assert j_disc <= j_cont * (1 + 1e-9)
    ideal = figures(shaped, cont)[1].tool_rms_m  # the continuous loop's
    tustin, discrete = sampled_figures(shaped, cont).tool_rms_m, sampled_figures(shaped, disc)
    assert ideal < discrete.tool_rms_m < tustin
    with pytest.raises(ArgumentError):
        dlqg(ActivePlant.from_linear(shaped.core.lin, IDEAL).shaped(iso8608("C", 1.0)))


def test_control_cli_runs_the_discrete_lqg(capsys):
    import json

    from platvib.cli import main

    assert main(["control", "--samples", "2", "--weight", "0.01", "--json"]) == 0
    tustin = json.loads(capsys.readouterr().out)
    assert main(["control", "--samples", "2", "--weight", "0.01", "--discrete", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["discrete"] and not tustin["discrete"]
    assert doc["worst"] == tustin["worst"]  # the continuous design's figures
    # at R = 0.01 the 1 kHz Tustin loop loses a factor of 3; the discrete design less
    assert doc["worst_sampled"]["tool_rms_m"] < 0.6 * tustin["worst_sampled"]["tool_rms_m"]
