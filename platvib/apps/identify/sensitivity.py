"""Parameters of model updating and the analytic sensitivities of the modes to them.

The parameters are spring stiffnesses (joints, the heave isolator) and, optionally, their
damping (the damping ratio ``zeta`` of the design's rule ``c = 2 zeta sqrt(k M_ii(q))``, or an
absolute damping ``c`` where the file gives one). They are handled in logarithms, so that a
fit keeps them positive and the sensitivities are relative (``d f / d ln p``).

At a pose ``q`` the mass matrix ``M(q)`` and the gravity stiffness ``dg/dq(q)`` do not depend
on any parameter: ``K(p) = K_fixed(q) + sum_j k_j e_j e_j^T``, with ``K_fixed`` the gravity
stiffness plus the springs that are not fitted. Every pose is linearised once; a parameter
update costs one small symmetric eigenproblem per pose. With mass-normalised shapes
(``phi^T M phi = 1``) the eigenvalue sensitivity is ``d lambda / d p = phi^T (dK/dp -
lambda dM/dp) phi = k_j phi_j^2`` per unit ``ln k_j`` (``dM/dp = 0``), so
``d f / d ln k_j = k_j phi_j^2 / (8 pi^2 f)``.

Damping ratios of the modes come from the damped quadratic eigenproblem
``(s^2 M + s C + K) x = 0`` (the first-order system's eigenvalues, as
:func:`platvib.analysis.modes.modes`), with ``d s = -x^T (s dC + dK) x / x^T (2 s M + C) x``
(symmetric matrices, unconjugated products) and ``zeta = -Re(s) / |s|``. Under the damping
rule ``dC/d ln k_j = k_j dc_j/dk_j`` on that diagonal entry, the rule's own derivative
(:func:`platvib.model.damping.damping_stiffness_derivative`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from platvib.analysis.statespace import first_order, near_real
from platvib.constants import TWO_PI
from platvib.errors import ArgumentError, UnstableError
from platvib.model.damping import damping_stiffness_derivative, joint_damping, reference_mass
from platvib.model.spec import ModelSpec

__all__ = [
    "PARAM_KINDS",
    "Parameter",
    "PoseModels",
    "select_parameters",
]

#: The parameter groups of ``--params``.
PARAM_KINDS = ("stiffness", "damping")


@dataclass(frozen=True)
class Parameter:
    """One parameter of model updating.

    Attributes:
        name: ``<joint>.stiffness``, ``<joint>.damping_ratio``, ``<joint>.damping``, or the
            same with ``isolator`` for the heave isolator.
        owner: The joint name, or ``isolator``.
        kind: ``stiffness``, ``damping_ratio`` or ``damping``.
        dof: The free DOF the spring (and damper) acts on.
        value: Its value in the model [N m/rad, N/m, 1, N m s/rad or N s/m].
    """

    name: str
    owner: str
    kind: str
    dof: str
    value: float

    def __post_init__(self) -> None:
        if self.kind not in ("stiffness", "damping_ratio", "damping"):
            raise ArgumentError(f"unknown parameter kind {self.kind!r}", field="params")
        if not (math.isfinite(self.value) and self.value > 0):
            raise ArgumentError(
                f"{self.name} is {self.value}: a fitted parameter must be positive",
                field="params",
            )


def _owners(spec: ModelSpec, joints: Sequence[str] | None) -> list[tuple[str, object, str]]:
    """(owner name, object with stiffness/damping fields, DOF) of the chosen springs."""
    names = list(spec.joint_names)
    iso_ok = spec.isolator is not None and not spec.platform.rocking
    valid = names + (["isolator"] if iso_ok else [])
    if joints is None:
        chosen = valid
    else:
        chosen = list(dict.fromkeys(joints))
        bad = [j for j in chosen if j not in valid]
        if bad:
            extra = ""
            if "isolator" in bad and spec.isolator is not None:
                extra = " (a rocking platform's mounts are not fitted)"
            raise ArgumentError(
                f"unknown joint {bad[0]!r}{extra} (valid: {', '.join(valid)})",
                file=spec.source,
                field="joints",
            )
    by_name = {j.name: j for j in spec.joints}
    return [(n, spec.isolator, "z_s") if n == "isolator" else (n, by_name[n], n) for n in chosen]


def select_parameters(
    spec: ModelSpec,
    kinds: Sequence[str] = ("stiffness",),
    joints: Sequence[str] | None = None,
) -> tuple[Parameter, ...]:
    """The parameters to fit: stiffness (and damping) of the chosen joints and isolator.

    Args:
        spec: The model (as analysed: rigid / gravity-free already applied).
        kinds: Groups from :data:`PARAM_KINDS`.
        joints: Joint names and/or ``isolator`` (default: every joint, and the isolator of a
            heave platform).

    Raises:
        ArgumentError: an unknown group or joint, a damping the model does not have.
    """
    kinds = tuple(kinds)
    bad = [k for k in kinds if k not in PARAM_KINDS]
    if bad or not kinds or "stiffness" not in kinds:
        raise ArgumentError(
            f"must be stiffness or stiffness and damping, got {','.join(kinds)!r}",
            field="kinds",
        )
    params = []
    for owner, obj, dof in _owners(spec, joints):
        params.append(Parameter(f"{owner}.stiffness", owner, "stiffness", dof, obj.stiffness))
    if "damping" in kinds:
        for owner, obj, dof in _owners(spec, joints):
            if obj.damping_ratio is not None:
                kind, value = "damping_ratio", obj.damping_ratio
            elif obj.damping is not None:
                kind, value = "damping", obj.damping
            else:
                raise ArgumentError(
                    f"{owner} has no damping in the model: nothing to update",
                    file=spec.source,
                    field="kinds",
                )
            params.append(Parameter(f"{owner}.{kind}", owner, kind, dof, float(value)))
    return tuple(params)


def _pose_matrices(spec: ModelSpec, q: np.ndarray) -> tuple[np.ndarray, ...]:
    """Free-DOF ``M``, ``K`` (springs + gravity) and ``C`` of N poses, and the free DOF names,
    as the linear model builds them (every damper of the file: joints, isolator or mounts,
    tyres)."""
    if not spec.platform.rocking:
        from platvib.analysis.batch import BatchEngine

        engine = BatchEngine(spec)
        mats = engine.matrices(q)
        ix = np.ix_(engine.free_idx, engine.free_idx)
        return (
            mats.M_full[:, ix[0], ix[1]],
            mats.K_full[:, ix[0], ix[1]],
            mats.C_full[:, ix[0], ix[1]],
            engine.free_names,
        )
    from platvib.analysis.linear import linearize

    lins = [linearize(spec, list(row)) for row in q]
    return (
        np.array([lin.M for lin in lins]),
        np.array([lin.K for lin in lins]),
        np.array([lin.C for lin in lins]),
        lins[0].free_names,
    )


class PoseModels:
    """The model at N poses, ready for fast parameter updates.

    Args:
        spec: The model (rigid / gravity-free already applied).
        params: The parameters (:func:`select_parameters`).
        q: Arm joint values of the poses, ``(N, n_joints)`` [rad or m].
    """

    def __init__(self, spec: ModelSpec, params: Sequence[Parameter], q: np.ndarray):
        self.spec = spec
        self.params = tuple(params)
        self.q = np.atleast_2d(np.asarray(q, dtype=float))
        m, k, c, free = _pose_matrices(spec, self.q)
        self.free_names = tuple(free)
        self.M = m
        self.n_poses, self.n = m.shape[0], m.shape[1]
        self.p0 = np.array([p.value for p in self.params])
        self._dof = np.array([self.free_names.index(p.dof) for p in self.params], dtype=int)
        self._is_k = np.array([p.kind == "stiffness" for p in self.params])
        # the damping of the file at every pose, (N, n, n), as the linear model has it
        self._c_file = c
        stiff = [(i, p) for i, p in enumerate(self.params) if p.kind == "stiffness"]
        self.K_fixed = k.copy()
        for _, p in stiff:
            j = self.free_names.index(p.dof)
            self.K_fixed[:, j, j] -= p.value
        self._diag_m = np.stack([reference_mass(m, j) for j in range(self.n)], axis=1)
        self.linv = np.linalg.inv(np.linalg.cholesky(m))  # M = L L^T; Kt = L^-1 K L^-T

    def subset(self, keep: np.ndarray) -> PoseModels:
        """The same models at some of the poses.

        Args:
            keep: A boolean mask or indices of the poses.
        """
        new = object.__new__(PoseModels)
        new.__dict__.update(self.__dict__)
        for name in ("M", "K_fixed", "linv", "q", "_c_file", "_diag_m"):
            setattr(new, name, getattr(self, name)[keep])
        new.n_poses = len(new.q)
        return new

    # ------------------------------------------------------------------ damping
    def stiffness(self, values: np.ndarray) -> np.ndarray:
        """``K(p)`` at every pose, ``(N, n, n)``.

        Args:
            values: Parameter values [SI], in parameter order.
        """
        k = self.K_fixed.copy()
        for i in np.flatnonzero(self._is_k):
            j = self._dof[i]
            k[:, j, j] += values[i]
        return k

    def damping(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``C(p)`` at every pose, ``(N, n, n)``, and ``dC/d ln p``, ``(N, n_params, n)``
        (diagonal entries: every damper acts on one DOF).

        Args:
            values: Parameter values [SI], in parameter order.
        """
        c_full = self._c_file.copy()
        k_of = {}
        for i, p in enumerate(self.params):
            if p.kind == "stiffness":
                k_of[p.owner] = values[i]
        dc = np.zeros((self.n_poses, len(self.params), self.n))
        owners = {p.owner: p for p in self.params}
        for owner, p in owners.items():
            obj = self.spec.isolator if owner == "isolator" else self._joint(owner)
            j = self._dof[self.params.index(p)]
            k = k_of.get(owner, obj.stiffness)
            zeta = self._value(values, owner, "damping_ratio", obj.damping_ratio)
            c_abs = self._value(values, owner, "damping", obj.damping)
            if c_abs is not None:
                c_full[:, j, j] = c_abs
            elif zeta is not None:
                c_full[:, j, j] = joint_damping(k, None, zeta, self._diag_m[:, j])
                if owner in k_of:  # d c / d ln k = k dc/dk, by the rule's own derivative
                    dc[:, self._index(owner, "stiffness"), j] = k * damping_stiffness_derivative(
                        k, None, zeta, self._diag_m[:, j]
                    )
            for kind in ("damping_ratio", "damping"):
                if self._index(owner, kind) is not None:
                    dc[:, self._index(owner, kind), j] = c_full[:, j, j]
        return c_full, dc

    def _joint(self, name: str):
        return next(j for j in self.spec.joints if j.name == name)

    def _index(self, owner: str, kind: str) -> int | None:
        for i, p in enumerate(self.params):
            if p.owner == owner and p.kind == kind:
                return i
        return None

    def _value(self, values, owner, kind, default):
        i = self._index(owner, kind)
        return default if i is None else values[i]

    # ------------------------------------------------------------------ undamped modes
    def undamped(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Natural frequencies, mass-normalised shapes and ``d f / d ln p`` at every pose.

        Args:
            values: Parameter values [SI], in parameter order.

        Returns:
            ``f`` ``(N, n)`` [Hz] ascending, ``phi`` ``(N, n, n)`` (columns: modes),
            ``dfdp`` ``(N, n, n_params)`` [Hz per unit ln p] (zero for damping parameters).

        Raises:
            UnstableError: K is not positive definite at some pose.
        """
        values = np.asarray(values, dtype=float)
        kt = self.linv @ self.stiffness(values) @ self.linv.transpose(0, 2, 1)
        lam, vec = np.linalg.eigh(kt)
        if np.any(lam <= 0):
            bad = int(np.argmax(np.any(lam <= 0, axis=1)))
            raise UnstableError(
                f"the model is statically unstable at pose {bad + 1} "
                f"(q = {np.round(self.q[bad], 4).tolist()}) with these parameters",
                file=self.spec.source,
            )
        phi = self.linv.transpose(0, 2, 1) @ vec
        f = np.sqrt(lam) / TWO_PI
        dfdp = np.zeros((self.n_poses, self.n, len(self.params)))
        for i in np.flatnonzero(self._is_k):
            dlam = values[i] * phi[:, self._dof[i], :] ** 2
            dfdp[:, :, i] = dlam / (2.0 * TWO_PI**2 * f)
        return f, phi, dfdp

    # ------------------------------------------------------------------ damped modes
    def damping_ratios(self, values: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Damping ratio of each undamped mode and ``d zeta / d ln p``.

        Each undamped mode (column of ``phi``) is paired with the damped eigenvalue whose
        displacement shape ``x`` has the largest ``|x^T M phi|``.

        Args:
            values: Parameter values [SI], in parameter order.
            phi: Mass-normalised undamped shapes at every pose, ``(N, n, n)``.

        Returns:
            ``zeta`` ``(N, n)`` and ``dzdp`` ``(N, n, n_params)``; NaN for a mode with no
            oscillating damped partner (overdamped).
        """
        values = np.asarray(values, dtype=float)
        n, npar = self.n, len(self.params)
        k = self.stiffness(values)
        c, dc = self.damping(values)
        a = first_order(self.M, c, k)
        s_all, v_all = np.linalg.eig(a)
        zeta = np.full((self.n_poses, n), np.nan)
        dz = np.full((self.n_poses, n, npar), np.nan)
        dk = np.zeros((npar, n))
        for i in np.flatnonzero(self._is_k):
            dk[i, self._dof[i]] = values[i]
        for pose in range(self.n_poses):
            up = (s_all[pose].imag > 0) & ~near_real(s_all[pose])
            s, x = s_all[pose][up], v_all[pose][:n, up]
            mm = self.M[pose]
            score = np.abs(x.T @ mm @ phi[pose]) / np.linalg.norm(x, axis=0)[:, None]
            for r in range(n):
                if s.size == 0:
                    break
                b = int(np.argmax(score[:, r]))
                sb, xb = s[b], x[:, b]
                den = xb @ ((2.0 * sb) * mm + c[pose]) @ xb
                x2 = xb * xb
                ds = -((sb * dc[pose] + dk) @ x2) / den  # (npar,)
                mag = abs(sb)
                zeta[pose, r] = -sb.real / mag
                dmag = (sb.real * ds.real + sb.imag * ds.imag) / mag
                dz[pose, r] = -(ds.real * mag - sb.real * dmag) / mag**2
        return zeta, dz
