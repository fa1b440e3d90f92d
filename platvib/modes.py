"""Modes of a linear model: natural frequencies, shapes, damped modes, participation, sag.

Natural frequencies and mass-normalised shapes solve the undamped problem
``K phi = omega^2 M phi`` (by Cholesky reduction to a standard symmetric problem);
the damped modes are the eigenvalues ``lambda`` of the first-order system, with
frequency ``Im(lambda)/2 pi`` and damping ratio ``-Re(lambda)/|lambda|``. Results
check themselves with :meth:`Modes.residual`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.errors import UnstableError
from platvib.linear import LinearModel

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, eq=False)
class Modes:
    """Modes of a linear model (all lists ascending in frequency).

    Attributes:
        linear: The linear model.
        omega: Undamped natural angular frequencies [rad/s].
        shapes: Mass-normalised mode shapes, one column per mode (``phi^T M phi = I``).
        eigenvalues: Eigenvalues of the first-order system with ``Im >= 0``, by ascending
            ``Im`` (an overdamped mode gives two real ones) [1/s].
        participation: Participation factors ``phi_r^T M r`` for rigid vertical motion r [kg^0.5].
        total_mass: Mass that moves with rigid vertical motion ``r^T M r`` [kg].
    """

    linear: LinearModel
    omega: np.ndarray
    shapes: np.ndarray
    eigenvalues: np.ndarray
    participation: np.ndarray
    total_mass: float

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies [Hz]."""
        return self.omega / TWO_PI

    @property
    def damped_frequencies_hz(self) -> np.ndarray:
        """Damped natural frequencies ``Im(lambda)/2 pi`` [Hz]."""
        return self.eigenvalues.imag / TWO_PI

    @property
    def damping_ratios(self) -> np.ndarray:
        """Damping ratios ``-Re(lambda)/|lambda|`` of the damped modes."""
        return -self.eigenvalues.real / np.abs(self.eigenvalues)

    @property
    def effective_mass(self) -> np.ndarray:
        """Effective modal mass for vertical base excitation ``(phi^T M r)^2`` [kg]."""
        return self.participation**2

    @property
    def effective_mass_fraction(self) -> np.ndarray:
        """Effective modal mass as a fraction of the vertically moving mass."""
        return self.effective_mass / self.total_mass

    def static_sag(self, joints_only: bool = False) -> np.ndarray:
        """Static sag of the tool under gravity, ``J K^-1 g``, ground axes [m].

        Args:
            joints_only: Use only the arm joints' compliance (isolator and tyre rigid).
        """
        return static_sag(self.linear, joints_only=joints_only)

    def residual(self) -> float:
        """Largest relative residual of the undamped and damped problems and of M-orthonormality.

        Returns:
            ``max`` over modes of ``|K phi - w^2 M phi| / (|K| |phi|)``, of
            ``|(l^2 M + l C + K) v| / ((|l|^2 |M| + |l| |C| + |K|) |v|)``, and of
            ``|Phi^T M Phi - I|``. Near machine precision for a sound result.
        """
        lin = self.linear
        m, c, k = lin.M, lin.C, lin.K
        phi = self.shapes
        r1 = np.linalg.norm(k @ phi - (m @ phi) * self.omega**2, axis=0)
        r1 = r1 / (np.linalg.norm(k, 2) * np.linalg.norm(phi, axis=0))
        r3 = np.abs(phi.T @ m @ phi - np.eye(lin.n)).max() if lin.n else 0.0
        lam, vec = damped_eigen(lin)
        nm, nc, nk = (np.linalg.norm(x, 2) for x in (m, c, k))
        r2 = []
        for i in range(lam.size):
            v = vec[:, i]
            res = (lam[i] ** 2 * m + lam[i] * c + k) @ v
            den = (abs(lam[i]) ** 2 * nm + abs(lam[i]) * nc + nk) * np.linalg.norm(v)
            r2.append(np.linalg.norm(res) / den)
        return float(max([r1.max(initial=0.0), r3, max(r2, default=0.0)]))

    def summary(self) -> dict:
        """A JSON-ready dict with the design's keys for ``platvib modes --json``."""
        lin = self.linear
        return {
            "model": lin.spec.name,
            "variant": lin.variant,
            "gravity": lin.gravity,
            "q": dict(lin.q),
            "input_dof": lin.input_name,
            "dof_names": list(lin.free_names),
            "natural_frequencies_hz": self.natural_frequencies_hz.tolist(),
            "damped_frequencies_hz": self.damped_frequencies_hz.tolist(),
            "damping_ratios": self.damping_ratios.tolist(),
            "mode_shapes": self.shapes.T.tolist(),
            "effective_mass_fraction": self.effective_mass_fraction.tolist(),
            "effective_mass_kg": self.effective_mass.tolist(),
            "dominant_dof": [lin.free_names[i] for i in dominant_dofs(self)],
            "static_sag_m": self.static_sag().tolist(),
            "joint_sag_m": self.static_sag(joints_only=True).tolist(),
            "tool_position_m": lin.tool_position.tolist(),
            "residual": self.residual(),
        }


def dominant_dofs(result: Modes) -> list[int]:
    """Index of the DOF with the largest share of kinetic energy in each mode."""
    m = result.linear.M
    phi = result.shapes
    energy = phi * (m @ phi)
    return [int(i) for i in np.argmax(np.abs(energy), axis=0)]


def _reduce(lin: LinearModel) -> tuple[np.ndarray, np.ndarray]:
    """Inverse Cholesky factor ``L^-1`` of M and ``L^-1 K L^-T`` (symmetric)."""
    chol = np.linalg.cholesky(lin.M)
    linv = np.linalg.inv(chol)
    kt = linv @ lin.K @ linv.T
    return linv, 0.5 * (kt + kt.T)


def undamped(
    lin: LinearModel, reduced: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Natural angular frequencies [rad/s] and mass-normalised shapes of ``K phi = w^2 M phi``.

    Args:
        lin: The linear model.
        reduced: ``_reduce(lin)`` if already computed.

    Raises:
        UnstableError: K is not positive definite on the free DOFs (statically unstable).
    """
    linv, kt = reduced if reduced is not None else _reduce(lin)
    w2, y = np.linalg.eigh(kt)
    if w2.size and w2[0] <= 0:
        raise UnstableError(
            f"the configuration is statically unstable: K - omega^2 M has a negative eigenvalue "
            f"{w2[0]:.6g} s^-2 (gravity stiffness exceeds the springs)",
            file=lin.spec.source,
            field="q",
        )
    phi = linv.T @ y
    # a deterministic sign: largest component positive
    idx = np.argmax(np.abs(phi), axis=0)
    signs = np.sign(phi[idx, np.arange(phi.shape[1])])
    signs[signs == 0] = 1.0
    return np.sqrt(w2), phi * signs


def damped_eigenvalues(
    lin: LinearModel, reduced: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """Eigenvalues of the first-order system with ``Im >= 0``, ascending in ``Im`` [1/s]."""
    linv, kt = reduced if reduced is not None else _reduce(lin)
    ct = linv @ lin.C @ linv.T
    n = lin.n
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -kt
    a[n:, n:] = -ct
    return _select(np.linalg.eigvals(a))


def damped_eigen(lin: LinearModel) -> tuple[np.ndarray, np.ndarray]:
    """Damped eigenvalues (as :func:`damped_eigenvalues`) and their displacement eigenvectors."""
    n = lin.n
    minv = np.linalg.inv(lin.M)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv @ lin.K
    a[n:, n:] = -minv @ lin.C
    lam, vec = np.linalg.eig(a)
    keep = _select_index(lam)
    return lam[keep], vec[:n, keep]


def _select_index(lam: np.ndarray) -> np.ndarray:
    tol = 1e-9 * np.maximum(np.abs(lam), 1e-300)
    keep = np.flatnonzero(lam.imag >= -tol)
    # a complex pair keeps its upper member only; real roots (overdamped) are all kept
    real = np.abs(lam.imag[keep]) <= tol[keep]
    keep = keep[(lam.imag[keep] > tol[keep]) | real]
    order = np.lexsort((np.abs(lam[keep]), lam.imag[keep]))
    return keep[order]


def _select(lam: np.ndarray) -> np.ndarray:
    out = lam[_select_index(lam)]
    return out.real + 1j * np.where(np.abs(out.imag) <= 1e-9 * np.abs(out), 0.0, out.imag)


def static_sag(lin: LinearModel, joints_only: bool = False) -> np.ndarray:
    """Static sag of the tool under gravity ``J K_spring^-1 g`` in the ground frame [m].

    The springs deflect by ``dq = -K_spring^-1 g(q)`` under the gravity load at the
    configuration, and the tool moves by ``J dq``: the accuracy lost to compliance.

    Args:
        lin: The linear model.
        joints_only: Only the arm joints deflect (isolator and tyre held rigid).
    """
    g = lin.gravity_load
    k = np.diag(lin.K_spring).copy()
    if joints_only:
        arm = set(lin.spec.joint_names)
        mask = np.array([n in arm for n in lin.free_names])
        dq = np.zeros(lin.n)
        dq[mask] = -g[mask] / k[mask]
    elif np.count_nonzero(lin.K_spring - np.diag(k)):  # mounts/tyres of a rocking platform
        dq = -np.linalg.solve(lin.K_spring, g)
    else:
        dq = -g / k
    return lin.tool_jacobian @ dq


def modes(lin: LinearModel) -> Modes:
    """Compute the modes of a linear model.

    Args:
        lin: The linear model (from :func:`platvib.linear.linearize`).

    Returns:
        The undamped and damped modes, participation and sag.

    Raises:
        UnstableError: K is not positive definite on the free DOFs.
    """
    omega, phi, lam = _solve_modes(lin)
    # rigid vertical motion of the whole chain: the first chain DOF (z_u or z_s) moved by 1
    free_idx = lin._cache.get("free_idx")
    if free_idx is None:
        free_idx = lin._cache["free_idx"] = [lin.dof_names.index(n) for n in lin.free_names]
    participation = phi.T @ lin.M_full[free_idx, 0]
    return Modes(
        linear=lin,
        omega=omega,
        shapes=phi,
        eigenvalues=lam,
        participation=participation,
        total_mass=float(lin.M_full[0, 0]),
    )


_LAPACK: tuple | None = None


def _lapack() -> tuple:
    """scipy's LAPACK wrappers ``(dsygvd, dgeev)``, imported on first use (scipy.linalg
    takes about 0.2 s to import, so the command line pays it only when it computes modes)."""
    global _LAPACK
    if _LAPACK is None:
        from scipy.linalg import lapack

        _LAPACK = (lapack.dsygvd, lapack.dgeev)
    return _LAPACK


def _solve_modes(lin: LinearModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Natural angular frequencies, mass-normalised shapes and damped eigenvalues.

    One LAPACK call each (the fast path of :func:`modes`; :func:`undamped` and
    :func:`damped_eigenvalues` are the reference path, used if LAPACK reports a failure):
    ``dsygvd`` solves ``K phi = w^2 M phi`` with ``phi^T M phi = I`` (Cholesky and
    reduction inside); the damped eigenvalues are those of the first-order system in
    modal coordinates ``[[0, I], [-Omega^2, -Phi^T C Phi]]`` (similar to
    ``[[0, I], [-M^-1 K, -M^-1 C]]``), from ``dgeev`` without eigenvectors.
    """
    n = lin.n
    if n == 0:
        reduced = _reduce(lin)
        omega, phi = undamped(lin, reduced)
        return omega, phi, damped_eigenvalues(lin, reduced)
    sygvd, geev = _lapack()
    w2, phi, info = sygvd(lin.K, lin.M)
    if info != 0:  # M not positive definite, or no convergence: the reference path says why
        reduced = _reduce(lin)
        omega, phi = undamped(lin, reduced)
        return omega, phi, damped_eigenvalues(lin, reduced)
    if w2[0] <= 0:
        raise _unstable(lin, w2[0])
    # a deterministic sign: largest component positive
    idx = np.argmax(np.abs(phi), axis=0)
    signs = np.sign(phi[idx, np.arange(n)])
    signs[signs == 0] = 1.0
    phi = phi * signs
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n].flat[:: n + 1] = -w2
    a[n:, n:] = -(phi.T @ lin.C @ phi)
    wr, wi, _, _, info = geev(a, compute_vl=0, compute_vr=0)
    lam = np.linalg.eigvals(a) if info != 0 else wr + 1j * wi
    return np.sqrt(w2), phi, _select_fast(lam)


def _select_fast(lam: np.ndarray) -> np.ndarray:
    """:func:`_select` with fewer temporaries: the same roots kept, ordered by ``Im`` then
    ``|lambda|`` with near-real roots counted as ``Im = 0`` (as :mod:`platvib.batch` does)."""
    tol = 1e-9 * np.maximum(np.abs(lam), 1e-300)
    imag = lam.imag
    real = np.abs(imag) <= tol
    keep = (imag > tol) | real
    out = np.where(real, lam.real + 0j, lam)[keep]
    return out[np.lexsort((np.abs(out), out.imag))]


def _unstable(lin: LinearModel, w2_min: float) -> UnstableError:
    return UnstableError(
        f"the configuration is statically unstable: K - omega^2 M has a negative eigenvalue "
        f"{w2_min:.6g} s^-2 (gravity stiffness exceeds the springs)",
        file=lin.spec.source,
        field="q",
    )
