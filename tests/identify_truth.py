"""Independent synthetic modal data for the model-updating tests (no platvib code path).

The mass matrix is the seed paper's ``sum m Jv^T Jv + Jw^T R I R^T Jw`` of
tests/test_mass_matrix.py (its own D-H transform and chain walk); the gravity stiffness is
the Hessian of the potential energy ``V = g sum_i m_i z_ci(q)`` by central finite differences
of that same independent chain; the modes come from scipy's generalised ``eigh``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from test_mass_matrix import _dh, _rpy, paper_mass_matrix


def _potential(spec, q_arm) -> float:
    """V = g sum_i m_i z_ci of the arm links (the platform's part is constant) [J]."""
    base = np.eye(4)
    base[2, 3] = spec.platform.height
    mount = np.eye(4)
    mount[:3, :3] = _rpy(*spec.platform.mount_rpy)
    mount[:3, 3] = spec.platform.mount_xyz
    frame = base @ mount
    v = 0.0
    for link, qi in zip(spec.links, q_arm):
        if link.joint == "revolute":
            frame = frame @ _dh(link.theta + qi, link.d, link.a, link.alpha)
        else:
            frame = frame @ _dh(link.theta, link.d + qi, link.a, link.alpha)
        v += link.mass * (frame[2, 3] + frame[2, :3] @ np.asarray(link.com))
    return spec.gravity * v


def gravity_hessian(spec, q_arm, h: float = 1e-4) -> np.ndarray:
    """d2V/dq2 over the arm joints by central differences (error ~1e-7 N m/rad)."""
    n = len(q_arm)
    q0 = np.asarray(q_arm, dtype=float)
    hess = np.zeros((n, n))
    for i in range(n):
        for j in range(i, n):
            total = 0.0
            for si, sj, w in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)):
                q = q0.copy()
                q[i] += si * h
                q[j] += sj * h
                total += w * _potential(spec, q)
            hess[i, j] = hess[j, i] = total / (4 * h * h)
    return hess


def truth_modes(spec, q_arm, stiffness: dict[str, float]) -> tuple[np.ndarray, np.ndarray, list]:
    """Natural frequencies [Hz], mass-normalised shapes and free DOF names of a D-H model.

    Args:
        spec: The model (heave platform, D-H links; gravity as given).
        q_arm: Arm joint values [rad or m].
        stiffness: Stiffness by joint name and ``isolator`` (others: the model's).
    """
    iso = spec.isolator is not None
    names = (["z_u", "z_s"] if iso else ["z_s"]) + [lk.name for lk in spec.links]
    n_plat = 2 if iso else 1
    m = paper_mass_matrix(spec, np.zeros(n_plat), q_arm)
    k = np.zeros_like(m)
    if spec.gravity > 0:
        k[n_plat:, n_plat:] = gravity_hessian(spec, q_arm)
    for i, lk in enumerate(spec.links):
        k[n_plat + i, n_plat + i] += stiffness.get(lk.name, lk.stiffness)
    if iso:
        k[1, 1] += stiffness.get("isolator", spec.isolator.stiffness)
    free = list(range(1, len(names)))  # the input (z_u, or z_s when rigid) is DOF 0
    lam, phi = scipy.linalg.eigh(k[np.ix_(free, free)], m[np.ix_(free, free)])
    return np.sqrt(lam) / (2 * np.pi), phi, [names[i] for i in free]


def random_poses(spec, n: int, rng) -> np.ndarray:
    """Poses inside +-2.5 rad on every joint (avoiding the stretched-out singular ones)."""
    return rng.uniform(-2.5, 2.5, size=(n, len(spec.links)))


def truth_damping_ratios(spec, q_arm, stiffness: dict[str, float], ratios: dict[str, float]):
    """Damping ratios of the modes, ascending in |lambda|, with ``c = 2 zeta sqrt(k M_ii)``.

    Every joint (and the isolator) takes its damping ratio from ``ratios`` (else the model's);
    the eigenvalues are those of the first-order matrix by scipy's general ``eig``.
    """
    iso = spec.isolator is not None
    n_plat = 2 if iso else 1
    m = paper_mass_matrix(spec, np.zeros(n_plat), q_arm)
    k = np.zeros_like(m)
    c = np.zeros_like(m)
    if spec.gravity > 0:
        k[n_plat:, n_plat:] = gravity_hessian(spec, q_arm)
    owners = [(n_plat + i, lk.name, lk) for i, lk in enumerate(spec.links)]
    if iso:
        owners.append((1, "isolator", spec.isolator))
    for j, name, obj in owners:
        kj = stiffness.get(name, obj.stiffness)
        k[j, j] += kj
        c[j, j] = 2 * ratios.get(name, obj.damping_ratio) * np.sqrt(kj * m[j, j])
    free = np.arange(1, len(m))
    mf, kf, cf = (x[np.ix_(free, free)] for x in (m, k, c))
    n = len(free)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.linalg.solve(mf, kf)
    a[n:, n:] = -np.linalg.solve(mf, cf)
    lam = scipy.linalg.eigvals(a)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    return -lam.real / np.abs(lam)
