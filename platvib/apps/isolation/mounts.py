"""Symmetric mounts of a rocking platform: the mount block of a linear model replaced.

Every mount gets one stiffness and one damping, so the ``(z_s, pitch_s, roll_s)`` block of
``K`` and ``C`` is ``k G`` and ``c G`` with ``G = sum_i T_i^T T_i`` (``T_i`` the rows that map
the platform's heave, pitch and roll to the vertical motion at mount i): a rank-3 update of
the model, no re-linearisation.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from platvib.errors import ArgumentError
from platvib.model.damping import reference_mass
from platvib.model.platform import mount_matrices, plane_rows, preload_stiffness

__all__ = ["mount_update", "with_symmetric_mounts"]


def mount_update(lin) -> tuple[list[int], np.ndarray]:
    """How symmetric mounts enter a rocking model: ``K = K_rest + k G``, ``C = C_rest + c G``.

    For ``platvib isolate`` over one mount stiffness ``k`` and damping ``c`` (every mount
    the same, :meth:`~platvib.model.spec.ModelSpec.with_mounts`): the isolator changes only the
    ``(z_s, pitch_s, roll_s)`` block, by the rank-3 matrix ``G = sum_i T_i^T T_i`` (a
    Woodbury update replaces the heave model's Sherman-Morrison one).

    Args:
        lin: A linear model of a rocking platform with mounts.

    Returns:
        Free-DOF indices of ``z_s, pitch_s, roll_s`` and the 3x3 ``G`` [1, m, m^2].
    """
    iso = lin.spec.isolator
    if iso is None or not lin.spec.platform.rocking:
        raise ArgumentError("needs a rocking model with an isolator", field="isolator.mounts")
    rows = plane_rows([m.xyz for m in iso.mounts])
    idx = [lin.free_names.index(n) for n in ("z_s", "pitch_s", "roll_s")]
    return idx, rows.T @ rows


def with_symmetric_mounts(lin, stiffness: float, damping: float):
    """The linear model with every mount set to one stiffness and damping, no re-linearisation.

    Only the ``(z_s, pitch_s, roll_s)`` block of ``K``, ``K_spring`` and ``C`` changes
    (``M``, the gravity stiffness and the input matrices do not depend on the mounts):
    the fast path of a mount search (``platvib isolate`` on a rocking platform). A damping
    ratio zeta of every mount is ``damping = 2 zeta sqrt(stiffness M[z_s, z_s] / N)``.

    Args:
        lin: A linear model of a rocking platform with mounts.
        stiffness: Stiffness of each mount [N/m].
        damping: Damping of each mount [N s/m].

    Returns:
        The linear model of ``lin.spec.with_mounts(stiffness=..., damping=...)``.
    """
    idx, g = mount_update(lin)
    iso = lin.spec.isolator
    i_s = lin.dof_names.index("z_s")
    k_old, c_old = mount_matrices(iso, reference_mass(lin.M_full, i_s))
    block = np.ix_(idx, idx)
    k, ks, c = lin.K.copy(), lin.K_spring.copy(), lin.C.copy()
    k[block] += float(stiffness) * g - k_old
    ks[block] += float(stiffness) * g - k_old
    c[block] += float(damping) * g - c_old
    spec = lin.spec.with_mounts(stiffness=stiffness, damping=damping)
    changes = {}
    if spec.gravity > 0 and len({m.stiffness for m in iso.mounts}) > 1:
        # unequal mounts before: the static mount loads (and their preload stiffness) change
        free = [lin.dof_names.index(nm) for nm in lin.free_names]
        g_all = np.zeros(len(lin.dof_names))
        g_all[free] = lin.gravity_load
        delta = preload_stiffness(spec, lin.dof_names, g_all)
        delta -= preload_stiffness(lin.spec, lin.dof_names, g_all)
        k += delta[np.ix_(free, free)]
        if lin.prescribed_names:
            b_idx = [lin.dof_names.index(nm) for nm in lin.prescribed_names]
            big_k = lin.B_k - delta[np.ix_(free, b_idx)] @ lin.P
            changes = {"B_k": big_k, "b_k": big_k @ np.ones(big_k.shape[1])}
    return dataclasses.replace(lin, spec=spec, K=k, K_spring=ks, C=c, **changes)
