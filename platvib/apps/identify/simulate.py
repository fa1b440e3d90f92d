"""Simulated measurements for demonstrations and benchmarks (not for validating the fit).

The modes come from :func:`platvib.analysis.modes.modes` of a "truth" model, with Gaussian
noise. A test of the fit must not use them (that would be an inverse crime: the data made
by the method under test); the package's tests make their data with an independent
implementation of the mass matrix, the gravity stiffness and the eigenproblem.
"""

from __future__ import annotations

import numpy as np

from platvib.apps.identify.data import ModalData
from platvib.model.spec import ModelSpec

__all__ = ["simulate_modes"]


def simulate_modes(
    truth: ModelSpec,
    poses: np.ndarray,
    n_modes: int = 4,
    *,
    rel_noise: float = 1e-3,
    damping_rel_noise: float | None = None,
    shape_dofs: tuple[str, ...] = (),
    seed: int = 0,
) -> ModalData:
    """Measured modes of a truth model at some poses, with relative Gaussian noise.

    Args:
        truth: The model whose modes are "measured".
        poses: Arm joint values, ``(N, n_joints)`` [rad or m].
        n_modes: The lowest modes measured at each pose.
        rel_noise: Relative standard deviation of the frequencies (also written as std_hz).
        damping_rel_noise: Relative std of measured damping ratios (None: not measured).
        shape_dofs: DOFs whose mode-shape components are measured (no noise).
        seed: Noise seed.
    """
    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes

    rng = np.random.default_rng(seed)
    q, mode, f, zeta, shapes = [], [], [], [], []
    for pose in np.atleast_2d(poses):
        res = modes(linearize(truth, list(pose)))
        rows = [res.linear.free_names.index(d) for d in shape_dofs]
        for r in range(n_modes):
            q.append(pose)
            mode.append(r + 1)
            f.append(res.natural_frequencies_hz[r])
            zeta.append(res.damping_ratios[r])
            shapes.append(res.shapes[rows, r])
    f = np.array(f)
    std = rel_noise * f
    kwargs = {}
    if damping_rel_noise is not None:
        z = np.array(zeta)
        kwargs["damping_ratio"] = z * (1 + damping_rel_noise * rng.standard_normal(len(z)))
        kwargs["damping_std"] = damping_rel_noise * z
    if shape_dofs:
        kwargs["shape_dofs"] = tuple(shape_dofs)
        kwargs["shapes"] = np.array(shapes)
    return ModalData.from_rows(
        truth.joint_names,
        np.array(q),
        mode,
        f + std * rng.standard_normal(len(f)),
        std_hz=std,
        **kwargs,
    )
