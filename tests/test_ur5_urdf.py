"""The D-H -> URDF logic reproduces a manufacturer URDF: example-robot-data's UR5.

A platvib model with UR5's published D-H table whose links carry the inertials of
``ur5_robot.urdf`` (re-expressed in the D-H frames) must have the arm mass matrix of
that URDF. The URDF's base frame is rotated by pi about z from the D-H base frame, and
its link frames differ from the D-H frames by constant transforms: both are found
numerically here, and checked to be constant over random configurations. The URDF's
own inertias are used on both sides (its wrist inertias are not physical figures, see
known traps of that file, but they are the same numbers on both sides).
"""

from __future__ import annotations

import itertools
import math

import example_robot_data as erd
import numpy as np
import pinocchio as pin
import pytest
from conftest import make_link, make_spec

from platvib.model.multibody import build

# UR5, as published by Universal Robots (standard D-H)
UR5_D = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
UR5_A = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
UR5_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
#: The URDF's base frame in the D-H base frame: a rotation by pi about z.
BASE = np.diag([-1.0, -1.0, 1.0, 1.0])
#: The URDF writes pi/2 as 1.57079632679 (5e-12 short): its geometry matches the D-H
#: table to about 1e-11, so frame transforms are compared to 1e-10.
GEOM_TOL = 1e-10
#: The issue's tolerance on M (relative, Frobenius norm).
M_TOL = 1e-10


def _dh(theta, d, a, alpha):
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def dh_frames(q_dh):
    """D-H frames 0..6 of the UR5 in its base frame."""
    frames = [np.eye(4)]
    for qi, d, a, alpha in zip(q_dh, UR5_D, UR5_A, UR5_ALPHA):
        frames.append(frames[-1] @ _dh(qi, d, a, alpha))
    return frames


@pytest.fixture(scope="module")
def ur5():
    robot = erd.load("ur5")
    assert robot.urdf.endswith("ur5_robot.urdf")
    model = robot.model
    assert model.nq == model.nv == 6
    return model, model.createData()


def _urdf_links(ur5, q_u):
    """URDF link (joint) frames 1..6 in the D-H base frame."""
    model, data = ur5
    pin.forwardKinematics(model, data, q_u)
    return [BASE @ data.oMi[j].homogeneous for j in range(1, 7)]


def _urdf_tool(ur5, q_u):
    model, data = ur5
    pin.framesForwardKinematics(model, data, q_u)
    return (BASE @ data.oMf[model.getFrameId("ee_link")].homogeneous)[:3, 3]


def _joint_map(ur5):
    """Signs s and offsets o with q_dh = s q_urdf + o.

    s: the URDF joint axis (world) against the D-H z_{j-1} at the zero pose.
    o: multiples of pi/2 on joints 1-5 that put the D-H tool point (origin of frame 6)
    on the URDF's ``ee_link`` at random configurations (joint 6 does not move that point;
    its offset is taken as 0 and absorbed in the constant link transform).
    """
    model, data = ur5
    pin.computeJointJacobians(model, data, np.zeros(6))
    axes = BASE[:3, :3] @ np.array(data.J[3:, :])
    frames = dh_frames(np.zeros(6))
    signs = np.array([np.sign(frames[j][:3, 2] @ axes[:, j]) for j in range(6)])
    # axes are parallel (|cos| = 1) wherever the offsets are right: check after the search
    rng = np.random.default_rng(5)
    samples = rng.uniform(-math.pi, math.pi, size=(3, 6))
    tools = [_urdf_tool(ur5, qs) for qs in samples]
    best, best_err = None, np.inf
    for combo in itertools.product((0.0, math.pi / 2, math.pi, -math.pi / 2), repeat=5):
        offsets = np.array(combo + (0.0,))
        err = max(
            np.abs(dh_frames(signs * qs + offsets)[-1][:3, 3] - tool).max()
            for qs, tool in zip(samples, tools)
        )
        if err < best_err:
            best, best_err = offsets, err
    assert best_err < GEOM_TOL, f"no offsets put the D-H tool on ee_link (best {best_err:.3g} m)"
    return signs, best


def _link_transforms(ur5, signs, offsets, q_u):
    """X_j = (D-H frame j)^-1 (URDF link j frame) at a configuration."""
    q_dh = signs * q_u + offsets
    return [np.linalg.inv(d) @ u for d, u in zip(dh_frames(q_dh)[1:], _urdf_links(ur5, q_u))]


@pytest.fixture(scope="module")
def mapping(ur5):
    signs, offsets = _joint_map(ur5)
    x0 = _link_transforms(ur5, signs, offsets, np.zeros(6))
    return signs, offsets, x0


def test_joint_map_and_constant_link_transforms(ur5, mapping):
    signs, offsets, x0 = mapping
    # the D-H joint axes are the URDF's (parallel, same sense with these signs)
    assert np.all(np.abs(signs) == 1)
    rng = np.random.default_rng(11)
    for q_u in rng.uniform(-math.pi, math.pi, size=(20, 6)):
        x = _link_transforms(ur5, signs, offsets, q_u)
        for j in range(6):
            assert np.abs(x[j] - x0[j]).max() < GEOM_TOL, f"link {j + 1} transform varies"


def _dh_model_with_urdf_inertials(ur5, x0):
    model, _ = ur5
    links = []
    for j in range(6):
        inertia = model.inertias[j + 1]
        rot, trans = x0[j][:3, :3], x0[j][:3, 3]
        com = rot @ np.array(inertia.lever) + trans
        tensor = rot @ np.array(inertia.inertia) @ rot.T
        links.append(
            make_link(
                "revolute",
                d=UR5_D[j],
                a=UR5_A[j],
                alpha=UR5_ALPHA[j],
                mass=float(inertia.mass),
                com=com,
                inertia=(
                    tensor[0, 0],
                    tensor[1, 1],
                    tensor[2, 2],
                    tensor[0, 1],
                    tensor[0, 2],
                    tensor[1, 2],
                ),
            )
        )
    return make_spec(links, name="ur5_dh", gravity=0.0)


def test_dh_model_has_the_urdf_mass_matrix(ur5, mapping):
    model, data = ur5
    signs, offsets, x0 = mapping
    spec = _dh_model_with_urdf_inertials(ur5, x0)
    rb = build(spec)
    arm = slice(1, 7)  # z_s is the first DOF of the rigid variant
    jac = np.diag(signs)  # dq_dh = S dq_urdf, so M_urdf = S M_dh S
    rng = np.random.default_rng(12)
    worst = 0.0
    for q_u in rng.uniform(-math.pi, math.pi, size=(200, 6)):
        m_urdf = np.array(pin.crba(model, data, q_u))
        m_urdf = np.triu(m_urdf) + np.triu(m_urdf, 1).T
        q_dh = signs * q_u + offsets
        m_dh = rb.mass_matrix(rb.q_full(q_dh))[arm, arm]
        err = np.linalg.norm(jac @ m_dh @ jac - m_urdf) / np.linalg.norm(m_urdf)
        worst = max(worst, err)
    assert worst < M_TOL, f"largest relative error {worst:.3g}"


def test_dh_model_tool_is_the_urdf_end_effector(ur5, mapping):
    signs, offsets, x0 = mapping
    rb = build(_dh_model_with_urdf_inertials(ur5, x0))
    rng = np.random.default_rng(13)
    height = rb.spec.platform.height
    for q_u in rng.uniform(-math.pi, math.pi, size=(10, 6)):
        tool = rb.tool_position(rb.q_full(signs * q_u + offsets))
        expected = _urdf_tool(ur5, q_u) + np.array([0.0, 0.0, height])
        assert np.abs(tool - expected).max() < GEOM_TOL
