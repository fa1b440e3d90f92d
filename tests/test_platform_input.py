"""The platform's planar acceleration as an input: ``B`` against references that share no code.

References: closed forms (a pendulum arm on an accelerating cart, a horizontal arm on a
turning platform); a Lagrangian assembled in numpy from the bodies' placements (kinetic
energy ``T = sum 1/2 m |c'|^2 + 1/2 w^T I w``, velocities by finite differences of the
forward kinematics, base motion applied as a rigid planar displacement of every body: no
CRBA, no planar joint); RNEA with the base acceleration folded into gravity (surge, sway).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import make_link, make_spec, random_chain

from platvib.analysis.linear import linearize
from platvib.analysis.platform_input import frf_platform, platform_input_matrix, tool_rows
from platvib.model.multibody import build
from platvib.model.spec import load_model


def _placements(model, data, q):
    """World CoM and inertia tensor of every body (numpy from the FK placements)."""
    import pinocchio as pin

    pin.forwardKinematics(model, data, q)
    out = []
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        rot = np.array(data.oMi[i].rotation)  # a copy: data is overwritten by the next FK
        com = data.oMi[i].translation + rot @ inertia.lever
        out.append((inertia.mass, com, rot, rot @ inertia.inertia @ rot.T))
    return out


def _lagrangian_b(lin) -> np.ndarray:
    """``d^2 T / dq_f' d s'`` for the base velocities ``s' = (x', y', yaw')`` (numpy)."""
    rb = build(lin.spec)
    model, data = rb.model, rb.model.createData()
    q0 = rb.q_full([lin.q[n] for n in lin.spec.joint_names])
    h = 1e-3
    steps = ((-2, 1 / 12), (-1, -8 / 12), (1, 8 / 12), (2, -1 / 12))  # 4th-order central
    base = _placements(model, data, q0)
    ez = np.array([0.0, 0.0, 1.0])
    b = np.zeros((lin.n, 3))
    for row, name in enumerate(lin.free_names):
        j = rb.dof_names.index(name)
        dc = [np.zeros(3) for _ in base]
        dr = [np.zeros((3, 3)) for _ in base]
        for k, wgt in steps:
            q = q0.copy()
            q[j] += k * h
            for body, (_, com, rot, _) in enumerate(_placements(model, data, q)):
                dc[body] += wgt * com / h
                dr[body] += wgt * rot / h
        for body, (mass, com, rot, inertia) in enumerate(base):
            skew = dr[body] @ rot.T  # [w]x of the joint's unit rate
            omega = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
            b[row, 0] += mass * dc[body][0]
            b[row, 1] += mass * dc[body][1]
            b[row, 2] += mass * dc[body] @ np.cross(ez, com) + omega @ inertia @ ez
    return b


def _rnea_b_translation(lin) -> np.ndarray:
    """Surge and sway columns: RNEA with gravity g - a minus RNEA with g (held at rest)."""
    import pinocchio as pin

    rb = build(lin.spec)
    model = rb.model.copy()
    data = model.createData()
    q = rb.q_full([lin.q[n] for n in lin.spec.joint_names])
    zero = np.zeros(model.nv)
    free = [rb.dof_names.index(n) for n in lin.free_names]
    cols = []
    for axis in range(2):
        acc = np.zeros(3)
        acc[axis] = 1.0
        model.gravity.linear = np.array([0.0, 0.0, -9.81]) - acc
        loaded = pin.rnea(model, data, q, zero, zero).copy()
        model.gravity.linear = np.array([0.0, 0.0, -9.81])
        cols.append((loaded - pin.rnea(model, data, q, zero, zero))[free])
    return np.column_stack(cols)


def _close(b, ref, rtol=1e-9):
    scale = max(np.abs(ref).max(), 1.0)
    assert np.abs(b - ref).max() <= rtol * scale, (b, ref)


@pytest.mark.parametrize("isolated", [False, True])
def test_random_chains_match_the_lagrangian_and_rnea(rng, isolated):
    for n_links in (1, 3, 6):
        spec = random_chain(rng, n_links, isolated=isolated)
        q = rng.uniform(-math.pi, math.pi, n_links)
        lin = linearize(spec, q, gravity=False)
        b = platform_input_matrix(lin)
        _close(b, _lagrangian_b(lin))
        _close(b[:, :2], _rnea_b_translation(lin))


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_urdf_arms_match_the_lagrangian(name, rng):
    spec = load_model(name)
    for variant in (False, True):
        q = rng.uniform(-2.0, 2.0, len(spec.joints))
        lin = linearize(spec, q, rigid=variant)
        b = platform_input_matrix(lin)
        _close(b, _lagrangian_b(lin))
        _close(b[:, :2], _rnea_b_translation(lin))


def test_rocking_platform_pitches_on_its_mounts():
    """With an isolator on four mounts the sprung body's pitch and roll are free: braking
    (surge) loads pitch_s, and B matches the Lagrangian there too."""
    from platvib.model.platform import rocking

    spec = rocking(
        load_model("paper"), [(sx * 0.4, sy * 0.3, -0.15) for sx in (1, -1) for sy in (1, -1)]
    )
    lin = linearize(spec)
    b = platform_input_matrix(lin)
    _close(b, _lagrangian_b(lin))
    pitch = lin.free_names.index("pitch_s")
    assert abs(b[pitch, 0]) > 1.0  # kg m: the whole sprung mass above the pitch axis


def test_pendulum_on_an_accelerating_cart_closed_form():
    """One revolute link on a horizontal axis (mount roll pi/2, yaw psi), point mass m at
    radius l: ``B = m l sin(theta) (-cos psi, -sin psi, p_y cos psi - p_x sin psi)``."""
    m, l, psi, px, py = 2.5, 0.7, 0.4, 0.12, -0.23
    spec = make_spec(
        [make_link(a=l, mass=m, com=(0, 0, 0), inertia=(0.01, 0.02, 0.03))],
        mount_xyz=(px, py, 0.05),
        mount_rpy=(math.pi / 2, 0.0, psi),
    )
    for theta in (0.3, 1.2, 2.5):
        lin = linearize(spec, [theta])
        s = math.sin(theta)
        expected = (
            m
            * l
            * s
            * np.array([-math.cos(psi), -math.sin(psi), py * math.cos(psi) - px * math.sin(psi)])
        )
        assert lin.free_names == ("theta1",)
        _close(platform_input_matrix(lin)[0], expected)
        assert abs(lin.M[0, 0] - (m * l * l + 0.03)) < 1e-9


def test_horizontal_arm_on_a_turning_platform_closed_form():
    """A vertical joint axis at (p_x, p_y):
    ``B = (-m l s, m l c, m l (l + p_x c + p_y s) + I_zz)``."""
    m, l, izz, px, py = 1.5, 0.4, 0.02, 0.3, -0.1
    spec = make_spec([make_link(a=l, mass=m, inertia=(0.01, 0.01, izz))], mount_xyz=(px, py, 0.1))
    for theta in (-2.0, 0.0, 0.8):
        lin = linearize(spec, [theta])
        c, s = math.cos(theta), math.sin(theta)
        expected = np.array([-m * l * s, m * l * c, m * l * (l + px * c + py * s) + izz])
        _close(platform_input_matrix(lin)[0], expected)


def test_frf_of_a_single_joint_is_the_oscillator():
    """Free DOF theta under surge: ``H = m l sin(theta) / (k + dg - w^2 M + i w c)``."""
    m, l, k = 2.0, 0.5, 800.0
    spec = make_spec(
        [make_link(a=l, mass=m, inertia=(2e-3, 3e-3, 4e-3), stiffness=k, damping=3.0)],
        mount_rpy=(math.pi / 2, 0.0, 0.0),
    )
    lin = linearize(spec, [1.0], gravity=False)
    freq = np.array([0.5, 3.0, 7.0])
    resp = frf_platform(lin, ["theta1", "ee_x", "z_s"], freq, "ax")
    w = 2 * math.pi * freq
    h = m * l * math.sin(1.0) / (k - w**2 * (m * l * l + 4e-3) + 1j * w * 3.0)
    np.testing.assert_allclose(resp.response[0], h, rtol=1e-12)
    # the tool x deviation: d(l cos theta)/d theta = -l sin theta per radian
    np.testing.assert_allclose(resp.response[1], -l * math.sin(1.0) * h, rtol=1e-12)
    assert np.all(resp.response[2] == 0)  # a prescribed DOF follows the level ground
    assert resp.units[0] == "rad/(m/s^2)"
    assert tool_rows(lin, ["ee_x"]).shape == (1, 1)


def test_frf_command_takes_the_platform_inputs(capsys):
    import json

    from platvib.cli.main import main

    assert main(["frf", "--input", "ax", "--output", "ee_x", "--points", "3", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["input"] == "ax" and doc["units"] == "m/(m/s^2)"
    lin = linearize(load_model("paper"))
    ref = frf_platform(lin, "ee_x", np.array(doc["frequency_hz"]), "ax").response[0]
    np.testing.assert_allclose(doc["real"], ref.real, rtol=1e-12, atol=0)
    assert main(["frf", "--input", "yaw", "--speed", "1"]) == 2
    assert "--input yaw takes no --speed" in capsys.readouterr().err
