"""The Pinocchio model of a platvib spec (Pinocchio stays behind this module and linear.py).

:func:`build` turns a validated :class:`~platvib.model.spec.ModelSpec` into its generated
URDF and a Pinocchio model, cached per spec, and offers the few rigid-body
quantities the linear model needs: the mass matrix (CRBA), the generalised gravity
and its derivative, and the tool Jacobian.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from platvib.model.spec import ModelSpec
from platvib.model.urdf import generate_urdf

__all__ = [
    "build",
    "RigidBodyModel",
]


@dataclass
class RigidBodyModel:
    """A Pinocchio model with its names.

    Attributes:
        spec: The model spec it was built from.
        urdf: The generated URDF text.
        model: ``pinocchio.Model``.
        data: ``pinocchio.Data`` (scratch; not thread-safe).
        dof_names: DOF names in velocity order (equal to the spec's ``dof_names()``).
        tool_frame: Frame id of ``tool``.
    """

    spec: ModelSpec
    urdf: str
    model: Any
    data: Any
    dof_names: tuple[str, ...]
    tool_frame: int

    @property
    def nv(self) -> int:
        """Number of DOFs."""
        return int(self.model.nv)

    def q_full(self, q_arm) -> np.ndarray:
        """The full configuration vector (platform DOFs at 0) for arm values ``q_arm``.

        Args:
            q_arm: Arm joint values [rad or m], one per joint.
        """
        q = np.zeros(self.model.nq)
        n_plat = self.nv - len(self.spec.joints)
        q[n_plat:] = np.asarray(q_arm, dtype=float)
        return q

    def stiffness_terms(self, q: np.ndarray, gravity: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """``M(q)`` and ``dg/dq`` as Pinocchio gives it, at one configuration, in one pass.

        ``M`` is :meth:`mass_matrix`'s, bit for bit, without its per-call import and index
        building; ``dg/dq`` is not symmetrised: :meth:`gravity_derivative` is
        ``0.5 * (dg + dg.T)`` of it, which the caller forms on the block it reads.

        Args:
            q: Full configuration vector.
            gravity: Also compute ``dg/dq`` (else None).

        Returns:
            ``(M, dg_dq)``.
        """
        pin = _PIN[0] if _PIN else _pin()
        model, data = self.model, self.data
        m = pin.crba(model, data, q)  # a fresh C-ordered array, upper triangle filled
        np.copyto(m, m.T, where=self._strict_lower)  # the upper triangle mirrored, in one call
        if not gravity:
            return m, None
        return m, pin.computeGeneralizedGravityDerivatives(model, data, q)

    def load_terms(
        self, q: np.ndarray, gravity: bool
    ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """``g(q)``, the tool Jacobian and the tool position at one configuration (as
        :meth:`gravity`, :meth:`tool_jacobian` and :meth:`tool_position`, bit for bit; the
        tool placement comes from the Jacobian's own forward kinematics).

        Args:
            q: Full configuration vector.
            gravity: Also compute ``g(q)`` (else None).

        Returns:
            ``(g, J_tool (3 x nv), tool_position)``.
        """
        pin = _PIN[0] if _PIN else _pin()
        model, data = self.model, self.data
        g = pin.computeGeneralizedGravity(model, data, q) if gravity else None
        # rows 0-2 of a fresh array: a view is enough
        jac = pin.computeFrameJacobian(model, data, q, self.tool_frame, _PIN[1])[:3]
        return g, jac, data.oMf[self.tool_frame].translation.copy()

    def stacked_terms(self, q: np.ndarray, gravity: bool, full: bool) -> tuple:
        """:meth:`stiffness_terms` and, with ``full``, :meth:`load_terms` of N configurations,
        stacked on the first axis (the same Pinocchio calls, bit for bit, into preallocated
        arrays: a sweep's cost per configuration).

        Args:
            q: Full configuration vectors, ``(N, nv)``, C-contiguous.
            gravity: Also ``dg/dq`` and ``g(q)`` (else None).
            full: Also ``g(q)``, the tool Jacobian and the tool position (else None).

        Returns:
            ``(M (N, nv, nv), dg_dq (N, nv, nv), g (N, nv), J_tool (N, 3, nv),
            tool_position (N, 3))``, ``dg_dq`` not symmetrised (as :meth:`stiffness_terms`).
        """
        pin = _PIN[0] if _PIN else _pin()
        model, data = self.model, self.data
        n_cfg, nv = q.shape
        m = np.empty((n_cfg, nv, nv))
        dg = np.empty((n_cfg, nv, nv)) if gravity else None
        g = np.empty((n_cfg, nv)) if gravity and full else None
        jac = np.empty((n_cfg, 3, nv)) if full else None
        pos = np.empty((n_cfg, 3)) if full else None
        crba, derivative = pin.crba, pin.computeGeneralizedGravityDerivatives
        load, jacobian = pin.computeGeneralizedGravity, pin.computeFrameJacobian
        frame, world, placements = self.tool_frame, _PIN[1], data.oMf
        for i in range(n_cfg):
            qi = q[i]
            m[i] = crba(model, data, qi)  # the upper triangle, mirrored below
            if gravity:
                dg[i] = derivative(model, data, qi)
            if full:
                if gravity:
                    g[i] = load(model, data, qi)
                jac[i] = jacobian(model, data, qi, frame, world)[:3]
                pos[i] = placements[frame].translation
        np.copyto(m, m.transpose(0, 2, 1), where=self._strict_lower)  # as stiffness_terms
        return m, dg, g, jac, pos

    @functools.cached_property
    def _strict_lower(self) -> np.ndarray:
        """``nv x nv`` mask of the strict lower triangle."""
        return np.tri(self.nv, k=-1, dtype=bool)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) by CRBA, symmetric [kg, kg m, kg m^2].

        Args:
            q: Full configuration vector (:meth:`q_full`).
        """
        import pinocchio as pin

        m = pin.crba(self.model, self.data, q)
        m = np.array(m)
        iu = np.triu_indices_from(m, 1)
        m.T[iu] = m[iu]
        return m

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalised gravity g(q) (left-hand side of the equations of motion) [N, N m].

        Args:
            q: Full configuration vector (:meth:`q_full`).
        """
        import pinocchio as pin

        return np.array(pin.computeGeneralizedGravity(self.model, self.data, q))

    def gravity_derivative(self, q: np.ndarray) -> np.ndarray:
        """dg/dq, the gravity stiffness, symmetrised [N/m, N m/rad].

        Args:
            q: Full configuration vector (:meth:`q_full`).
        """
        import pinocchio as pin

        dg = np.array(pin.computeGeneralizedGravityDerivatives(self.model, self.data, q))
        return 0.5 * (dg + dg.T)

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """3 x nv translational Jacobian of the tool point, ground-frame axes [m/m, m/rad].

        Args:
            q: Full configuration vector (:meth:`q_full`).
        """
        import pinocchio as pin

        jac = pin.computeFrameJacobian(
            self.model, self.data, q, self.tool_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return np.array(jac[:3, :])

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        """Tool point in the ground frame [m].

        Args:
            q: Full configuration vector (:meth:`q_full`).
        """
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(self.data.oMf[self.tool_frame].translation)


#: ``[pinocchio, LOCAL_WORLD_ALIGNED]`` once imported (see :func:`_pin`).
_PIN: list = []


def _pin():
    """``pinocchio``, imported on first use (about 0.3 s), and its frame-type constant."""
    import pinocchio as pin

    if not _PIN:
        _PIN.extend((pin, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED))
    return pin


@functools.lru_cache(maxsize=64)
def build(spec: ModelSpec) -> RigidBodyModel:
    """Build (and cache) the Pinocchio model of a spec through its generated URDF.

    Args:
        spec: A validated model spec.

    Returns:
        The rigid-body model with gravity ``(0, 0, -spec.gravity)``.
    """
    import pinocchio as pin

    urdf = generate_urdf(spec)
    model = pin.buildModelFromXML(urdf)
    model.gravity.linear = np.array([0.0, 0.0, -spec.gravity])
    names = tuple(model.names[i] for i in range(1, model.njoints))
    expected = spec.dof_names()
    if names != expected or model.nv != len(expected) or model.nq != len(expected):
        raise RuntimeError(f"internal: Pinocchio joints {names} differ from the spec's {expected}")
    return RigidBodyModel(
        spec=spec,
        urdf=urdf,
        model=model,
        data=model.createData(),
        dof_names=names,
        tool_frame=model.getFrameId("tool"),
    )
