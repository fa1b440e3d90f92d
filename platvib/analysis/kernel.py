"""The linear-model kernel of a heave platform: the per-spec plan and the matrices of N poses.

:class:`Plan` holds what :func:`platvib.analysis.linear.linearize` needs of a spec that does not
depend on the configuration (the Pinocchio model, the springs and dampers of
:func:`platvib.model.damping.spring_table`, the index sets of the free and input DOFs);
``linearize`` is its one-configuration case, :meth:`Plan.stack` the N-configuration one (the
matrices of a sweep: :func:`platvib.analysis.linear.linearize_stack`), with the same
arithmetic, so that each row of a stack equals ``linearize``'s model bit for bit.
"""

from __future__ import annotations

import numpy as np

from platvib.model.damping import spring_table
from platvib.model.spec import ModelSpec

__all__ = ["Plan"]


class Plan:
    """What the linear model of a (heave-only) spec needs that does not depend on ``q``:
    the analysed spec, its Pinocchio model, the spring and damping data and the index sets
    of the free and prescribed DOFs; and the matrices of N configurations (:meth:`stack`).
    :func:`platvib.analysis.linear.linearize` builds one per spec and variant (its
    ``_plan``), so that one configuration costs the Pinocchio calls and a few array
    operations."""

    def __init__(self, spec: ModelSpec) -> None:
        from platvib.model.multibody import build

        self.spec = spec
        self.rb = rb = build(spec)
        names = self.names = rb.dof_names
        n_all = len(names)
        n_plat = n_all - len(spec.joints)
        # c = damping, or the damping rule on M_ii(q) for the DOFs in `rated`
        table = spring_table(spec, names)
        k, c_abs, zeta = table.stiffness, table.damping, table.ratio
        self.k, self.c_abs, self.zeta = k, c_abs, zeta
        self.rated = table.rated
        self.table = table
        iso = spec.isolator
        self.input_name = spec.input_dof()
        if self.input_name in names:
            b = self.b = names.index(self.input_name)
            free = [i for i in range(n_all) if i != b]
        else:  # tyre: the input is the ground under the tyre spring of z_u
            self.b = None
            free = list(range(n_all))
        self.free_names = tuple(names[i] for i in free)
        self.n_free = len(free)
        self.ix = np.ix_(free, free)
        self.f = slice(1, None) if free == list(range(1, n_all)) else np.array(free, dtype=np.intp)
        if self.b is None:
            b_k, b_c = np.zeros(n_all), np.zeros(n_all)
            b_k[0], b_c[0] = iso.tyre_stiffness, iso.tyre_damping
            self.tyre_input = (np.zeros(n_all), b_c, b_k, np.zeros(3))
        self.k_diag = np.diag(k)
        self.k_spring_free = np.diag(k[free])
        # C over the free DOFs: the absolute dampers, then the rule on the rated free DOFs
        # (a rated DOF that is not free enters no matrix: C is diagonal)
        self.c_free = np.diag(c_abs[free])
        position = {j: i for i, j in enumerate(free)}
        rated_free = [j for j in self.rated if j in position]
        self.rule = table.dampers(rated_free)  # the rule of spring_table's, as _assemble's
        # where the rule reads M_ii (in the flat M_full) and writes C_ii (in the flat C): one
        # take and one put per configuration
        self.m_take = np.array(rated_free, dtype=np.intp) * (n_all + 1)
        self.c_put = np.array([position[j] for j in rated_free], dtype=np.intp) * (self.n_free + 1)
        self.joint_names = spec.joint_names
        self.n_plat = n_plat
        self.q_platform = (0.0,) * n_plat  # the platform DOFs of the configuration vector
        self.gravity = spec.gravity > 0
        self.ff = (self.f, self.f) if isinstance(self.f, slice) else self.ix

    def stack(self, q: np.ndarray, full: bool = True) -> dict[str, np.ndarray]:
        """The full-DOF matrices of N arm configurations, stacked on the first axis: the
        kernel of a sweep of a Pinocchio model (:class:`platvib.analysis.batch.BatchEngine`).

        Per configuration only the Pinocchio calls of ``linearize`` (and with ``full`` of
        :meth:`deferred`) run, into preallocated arrays
        (:meth:`platvib.model.multibody.RigidBodyModel.stacked_terms`); the rest is one array
        operation over the stack, the same arithmetic as theirs, so that the free block of
        row ``i`` is ``linearize``'s ``M``, ``C`` and ``K`` at ``q[i]`` bit for bit.

        Args:
            q: Arm joint values, ``(N, n_joints)`` [rad or m] (validated by the caller).
            full: Also the gravity load and the tool's Jacobian and position.

        Returns:
            ``M_full``, ``K_full`` (springs + the symmetrised gravity derivative),
            ``C_full`` (diagonal: the damping rule on ``M_ii(q)``), each ``(N, n_all,
            n_all)``, and ``K_spring`` ``(N, n_all)`` (the spring diagonals); with ``full``
            also ``gravity_load`` ``(N, n_all)``, ``tool_jacobian`` ``(N, 3, n_all)`` and
            ``tool_position`` ``(N, 3)`` [m].
        """
        n_cfg, n_all = len(q), len(self.names)
        qv = np.zeros((n_cfg, n_all))
        qv[:, self.n_plat :] = q
        m, dg, g, jac, pos = self.rb.stacked_terms(qv, self.gravity, full)
        # K = 0.5 (dg + dg^T) + springs, as linearize's on the free block
        if dg is not None:
            k_full = np.add(dg, dg.transpose(0, 2, 1))
            k_full *= 0.5
            k_full += self.k_diag
        else:
            k_full = np.broadcast_to(self.k_diag, m.shape).copy()
        idx = np.arange(n_all)
        c_full = np.zeros(m.shape)
        c_full[:, idx, idx] = self.table.damping_diagonal(m[:, idx, idx])  # the rule, once
        out = {
            "M_full": m,
            "K_full": k_full,
            "C_full": c_full,
            "K_spring": np.broadcast_to(self.k, (n_cfg, n_all)).copy(),
        }
        if full:
            g = np.zeros((n_cfg, n_all)) if g is None else g
            out.update(gravity_load=g, tool_jacobian=jac, tool_position=pos)
        return out

    def deferred(self, qv: np.ndarray, m_full: np.ndarray, dg: np.ndarray | None) -> dict:
        """The deferred fields of one configuration's linear model (those a modal analysis
        does not read: :data:`platvib.analysis.linear._DEFERRED`), on first access.

        Args:
            qv: Full configuration vector (platform DOFs, then the arm's) [m, rad].
            m_full: Mass matrix over all DOFs at ``qv``.
            dg: Pinocchio's gravity derivative over all DOFs at ``qv`` (not symmetrised), or
                None without gravity.
        """
        g_full, jac, tool_pos = self.rb.load_terms(qv, self.gravity)
        g_full = np.zeros(len(self.names)) if g_full is None else g_full
        f, b = self.f, self.b
        if b is not None:
            b_m = -m_full[f, b]
            b_c = np.zeros(self.n_free)  # C is diagonal: no damper couples b to the free DOFs
            if dg is not None:  # -K[f, b] with K = 0.5 (dg + dg^T) + springs, as _assemble's
                col = dg[f, b] + dg[b, f]
                col *= 0.5
                col += self.k_diag[f, b]
                b_k = -col
            else:
                b_k = -self.k_diag[f, b]
            tool_input = jac[:, b].copy()
        else:
            b_m, b_c, b_k, tool_input = (x.copy() for x in self.tyre_input)
        return {
            "K_spring": self.k_spring_free.copy(),
            "b_m": b_m,
            "b_c": b_c,
            "b_k": b_k,
            "gravity_load": g_full[f].copy(),
            "tool_jacobian": jac[:, f].copy(),
            "tool_input": tool_input,
            "tool_position": tool_pos,
        }
