"""M(q) from Pinocchio's CRBA (through the generated URDF) against the seed paper's formula.

The reference is an independent numpy implementation of section III of the seed paper,

    M = sum_i  m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i,

with the centre-of-mass Jacobian columns ``z_{j-1} x (r_C - o_{j-1})``, ``z_{j-1}`` for a
revolute row and ``z_{j-1}``, ``0`` for a prismatic one, and the platform DOFs (``z_u``,
``z_s``) as prismatic joints along the ground's z axis. It shares no code with the
package: its own D-H transform, its own roll-pitch-yaw, its own chain walk.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_link, make_spec, random_box_inertia, random_chain

from platvib.analysis.linear import linearize
from platvib.model.multibody import build

#: Relative tolerance on M (Frobenius norm of the difference over that of M): both sides
#: are O(n) products of rotation matrices in double precision (~1e-15 each).
REL_TOL = 1e-10


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Rz(theta) Tz(d) Tx(a) Rx(alpha), written out from the four elementary transforms."""
    rz = np.eye(4)
    rz[:2, :2] = [[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]]
    tz = np.eye(4)
    tz[2, 3] = d
    tx = np.eye(4)
    tx[0, 3] = a
    rx = np.eye(4)
    rx[1:3, 1:3] = [[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]]
    return rz @ tz @ tx @ rx


def _rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw as the product Rz(yaw) Ry(pitch) Rx(roll)."""

    def rot(axis: int, angle: float) -> np.ndarray:
        c, s = np.cos(angle), np.sin(angle)
        i, j = [k for k in range(3) if k != axis]
        r = np.eye(3)
        r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
        if axis == 1:  # Ry has the sines the other way round
            r[i, j], r[j, i] = s, -s
        return r

    return rot(2, yaw) @ rot(1, pitch) @ rot(0, roll)


def _tensor(six) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = six
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def paper_mass_matrix(spec, q_platform, q_arm) -> np.ndarray:
    """Mass matrix of platform + arm by the seed paper's Jacobian formula.

    Args:
        spec: The model (only its numbers are read).
        q_platform: (z_u, z_s) with an isolator, (z_s,) without [m].
        q_arm: Arm joint values [rad or m].

    Returns:
        M over (z_u,) z_s, arm joints, in that order.
    """
    n_plat = len(q_platform)
    n_arm = len(spec.links)
    nv = n_plat + n_arm
    k = np.array([0.0, 0.0, 1.0])
    m_total = np.zeros((nv, nv))

    def add(mass, inertia_world, jv, jw):
        m_total[:, :] += mass * jv.T @ jv + jw.T @ inertia_world @ jw

    # unsprung body: moved by z_u only (its CoM at its frame origin)
    if n_plat == 2:
        jv = np.zeros((3, nv))
        jv[:, 0] = k
        add(spec.isolator.unsprung_mass, np.zeros((3, 3)), jv, np.zeros((3, nv)))
    # platform: moved by every platform DOF, no rotation
    jv = np.zeros((3, nv))
    jv[:, :n_plat] = k[:, None]
    add(spec.platform.mass, np.zeros((3, 3)), jv, np.zeros((3, nv)))

    base = np.eye(4)
    base[2, 3] = spec.platform.height + float(np.sum(q_platform))
    mount = np.eye(4)
    mount[:3, :3] = _rpy(*spec.platform.mount_rpy)
    mount[:3, 3] = spec.platform.mount_xyz
    frames = [base @ mount]  # frames[j] = T_j^0 (frame 0 is the arm's base)
    for link, qi in zip(spec.links, q_arm):
        if link.joint == "revolute":
            a_i = _dh(link.theta + qi, link.d, link.a, link.alpha)
        else:
            a_i = _dh(link.theta, link.d + qi, link.a, link.alpha)
        frames.append(frames[-1] @ a_i)

    for j, link in enumerate(spec.links, start=1):
        rot_j = frames[j][:3, :3]
        r_c = frames[j][:3, 3] + rot_j @ np.asarray(link.com)
        jv = np.zeros((3, nv))
        jw = np.zeros((3, nv))
        jv[:, :n_plat] = k[:, None]
        for i in range(1, j + 1):  # joint i moves about/along z_{i-1}
            z_prev = frames[i - 1][:3, 2]
            o_prev = frames[i - 1][:3, 3]
            col = n_plat + i - 1
            if spec.links[i - 1].joint == "revolute":
                jv[:, col] = np.cross(z_prev, r_c - o_prev)
                jw[:, col] = z_prev
            else:
                jv[:, col] = z_prev
        add(link.mass, rot_j @ _tensor(link.inertia) @ rot_j.T, jv, jw)
    return m_total


def _random_q(rng, spec):
    lo = np.array([-np.pi if link.joint == "revolute" else -0.3 for link in spec.links])
    return rng.uniform(lo, -lo)


def _rel_err(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_reference_formula_on_a_hand_case():
    """The reference itself: one vertical prismatic link of mass m on the platform."""
    spec = make_spec([make_link("prismatic", mass=2.5)], platform_mass=40.0)
    m = paper_mass_matrix(spec, [0.0], [0.1])
    np.testing.assert_allclose(m, [[42.5, 2.5], [2.5, 2.5]], rtol=0, atol=1e-15)


# (seed, number of links, isolated): 5 chains x 200 configurations = 1000 configurations
CHAINS = [(1, 1, False), (2, 3, True), (3, 5, False), (4, 6, True), (5, 7, False)]


@pytest.mark.parametrize(("seed", "n_links", "isolated"), CHAINS)
def test_crba_equals_paper_formula_on_random_chains(seed, n_links, isolated):
    rng = np.random.default_rng(1000 + seed)
    spec = random_chain(rng, n_links, isolated=isolated)
    rb = build(spec)
    assert rb.dof_names == spec.dof_names()
    n_plat = 2 if isolated else 1
    kinds = {link.joint for link in spec.links}
    worst = 0.0
    for _ in range(200):
        q_plat = rng.uniform(-0.05, 0.05, size=n_plat)
        q_arm = _random_q(rng, spec)
        m_pin = rb.mass_matrix(np.concatenate([q_plat, q_arm]))
        m_ref = paper_mass_matrix(spec, q_plat, q_arm)
        worst = max(worst, _rel_err(m_pin, m_ref))
    assert worst < REL_TOL, f"largest relative error {worst:.3g} over 200 configurations"
    if n_links >= 5:  # the long chains mix both joint types (the seeds are chosen so)
        assert kinds == {"revolute", "prismatic"}


def test_linearize_uses_the_same_mass_matrix():
    """linearize() partitions exactly this M: M_ff and b_m = -M_fb (the paper's M1, M2)."""
    rng = np.random.default_rng(77)
    spec = random_chain(rng, 4, isolated=True, gravity=0.0)
    q_arm = _random_q(rng, spec)
    lin = linearize(spec, q_arm)
    m_ref = paper_mass_matrix(spec, [0.0, 0.0], q_arm)
    assert _rel_err(lin.M_full, m_ref) < REL_TOL
    b = lin.dof_names.index(lin.input_name)
    free = [i for i in range(len(lin.dof_names)) if i != b]
    scale = np.linalg.norm(m_ref)
    assert np.abs(lin.M - m_ref[np.ix_(free, free)]).max() < REL_TOL * scale
    assert np.abs(lin.b_m + m_ref[free, b]).max() < REL_TOL * scale


@pytest.mark.parametrize(
    "mount_rpy", [(0.3, np.pi / 2, 0.2), (0.3, -np.pi / 2, -1.0), (np.pi, 0.0, np.pi)]
)
def test_gimbal_lock_mounts_and_right_angle_rows(mount_rpy):
    """Mounts at pitch +-pi/2 (the roll-pitch-yaw singularity of the URDF writer) and rows
    with alpha = +-pi/2, where the joint origins are written at pitch +-pi/2 too."""
    rng = np.random.default_rng(9)
    links = [
        make_link(
            "revolute" if k != 1 else "prismatic",
            theta=0.4,
            d=0.1,
            a=0.2,
            alpha=alpha,
            mass=2.0,
            com=(0.1, 0.05, -0.02),
            inertia=random_box_inertia(rng, 2.0),
        )
        for k, alpha in enumerate((np.pi / 2, -np.pi / 2, 0.3, np.pi / 2))
    ]
    spec = make_spec(links, mount_rpy=mount_rpy, mount_xyz=(0.1, 0.2, 0.3))
    rb = build(spec)
    for _ in range(20):
        q_arm = _random_q(rng, spec)
        q = np.concatenate([[0.02], q_arm])
        assert _rel_err(rb.mass_matrix(q), paper_mass_matrix(spec, [0.02], q_arm)) < REL_TOL
