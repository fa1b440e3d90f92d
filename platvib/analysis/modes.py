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

from platvib.analysis.linear import LinearModel
from platvib.analysis.statespace import first_order, near_real, static_instability
from platvib.errors import UnstableError

__all__ = [
    "damped_eigen",
    "damped_eigenvalues",
    "damped_modes",
    "dominant_dofs",
    "Modes",
    "modes",
    "select_rows",
    "solve_matrices",
    "static_sag",
    "TWO_PI",
    "undamped",
]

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
        damped_hz: One damped frequency per mode [Hz] (0 for an overdamped mode).
        zeta: One damping ratio per mode (above 1 for an overdamped mode).
    """

    linear: LinearModel
    omega: np.ndarray
    shapes: np.ndarray
    eigenvalues: np.ndarray
    participation: np.ndarray
    total_mass: float
    damped_hz: np.ndarray
    zeta: np.ndarray

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies [Hz]."""
        return self.omega / TWO_PI

    @property
    def damped_frequencies_hz(self) -> np.ndarray:
        """Damped natural frequencies ``Im(lambda)/2 pi`` [Hz], one per mode, ascending.

        An overdamped mode (two real roots) has damped frequency 0 and comes first.
        """
        return self.damped_hz

    @property
    def damping_ratios(self) -> np.ndarray:
        """Damping ratios ``-Re(lambda)/|lambda|``, one per mode, in the order of
        :attr:`damped_frequencies_hz`. An overdamped mode with real roots ``l1, l2`` has
        ``zeta = -(l1 + l2) / (2 sqrt(l1 l2))`` (> 1), the ratio of the equivalent
        ``s^2 + 2 zeta omega_n s + omega_n^2``."""
        return self.zeta

    @property
    def effective_mass(self) -> np.ndarray:
        """Effective modal mass for vertical base excitation ``(phi^T M r)^2`` [kg]."""
        return self.participation**2

    @property
    def effective_mass_fraction(self) -> np.ndarray:
        """Effective modal mass as a fraction of the vertically moving mass."""
        return self.effective_mass / self.total_mass

    def static_sag(self, joints_only: bool = True) -> np.ndarray:
        """Static sag of the tool under gravity, ``J dq`` with ``dq = -K_joint^-1 g``, ground
        axes [m]: the accuracy lost to joint compliance (docs/conventions.md).

        Args:
            joints_only: True (default): only the arm joints deflect. False: every spring
                (isolator and tyre too), i.e. where the tool ends up on the loaded platform.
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
        """A JSON-ready dict with the stable keys of ``platvib modes --json``."""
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
            "total_sag_m": self.static_sag(joints_only=False).tolist(),
            "tool_position_m": lin.tool_position.tolist(),
            "residual": self.residual(),
        }


def dominant_dofs(result: Modes) -> list[int]:
    """Index of the DOF with the largest share of kinetic energy in each mode.

    Args:
        result: Modes of a linear model.
    """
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
        raise _unstable(lin, w2[0])
    phi = linv.T @ y
    # a deterministic sign: largest component positive
    idx = np.argmax(np.abs(phi), axis=0)
    signs = np.sign(phi[idx, np.arange(phi.shape[1])])
    signs[signs == 0] = 1.0
    return np.sqrt(w2), phi * signs


def damped_eigenvalues(
    lin: LinearModel, reduced: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """Eigenvalues of the first-order system with ``Im >= 0``, ascending in ``Im`` [1/s].

    Args:
        lin: The linear model.
        reduced: ``_reduce(lin)`` if already computed.
    """
    linv, kt = reduced if reduced is not None else _reduce(lin)
    ct = linv @ lin.C @ linv.T
    return _select(np.linalg.eigvals(first_order(None, ct, kt)))


def damped_eigen(lin: LinearModel) -> tuple[np.ndarray, np.ndarray]:
    """Damped eigenvalues (as :func:`damped_eigenvalues`) and their displacement eigenvectors.

    Args:
        lin: The linear model.
    """
    n = lin.n
    lam, vec = np.linalg.eig(first_order(lin.M, lin.C, lin.K))
    keep = _select_index(lam)
    return lam[keep], vec[:n, keep]


def _select_index(lam: np.ndarray) -> np.ndarray:
    # a complex pair keeps its upper member only; real roots (overdamped) are all kept
    real = near_real(lam)
    keep = np.flatnonzero((lam.imag > 0) | real)
    order = np.lexsort((np.abs(lam[keep]), lam.imag[keep]))
    return keep[order]


def _select(lam: np.ndarray) -> np.ndarray:
    out = lam[_select_index(lam)]
    return out.real + 1j * np.where(near_real(out), 0.0, out.imag)


def select_rows(lam: np.ndarray, n: int) -> np.ndarray:
    """:func:`_select` per row of a stack ``(N, 2n)``: the first n kept, near-real ones real.

    Keep ``Im >= 0`` (the upper member of each complex pair, every real root), order by
    ``Im`` then ``|lambda|``.

    Args:
        lam: First-order eigenvalues per row, ``(N, 2n)`` [1/s].
        n: How many to keep per row (the number of modes).

    Returns:
        ``(N, n)`` selected eigenvalues.
    """
    mag = np.abs(lam)
    real = near_real(lam)
    keep = (lam.imag > 0) | real
    key_im = np.where(keep, np.where(real, 0.0, lam.imag), np.inf)
    order = np.lexsort((mag, key_im), axis=-1)[:, :n]
    sel = np.take_along_axis(lam, order, axis=1)
    return np.where(np.take_along_axis(real, order, axis=1), sel.real + 0j, sel)


def static_sag(lin: LinearModel, joints_only: bool = True) -> np.ndarray:
    """Static sag of the tool under gravity ``J dq``, ``dq = -K^-1 g(q)``, ground frame [m].

    The springs deflect by ``dq = -K^-1 g(q)`` under the gravity load at the configuration
    (K the spring stiffness, without the gravity stiffness: a first-order estimate), and the
    tool moves by ``J dq``: the accuracy lost to compliance.

    Args:
        lin: The linear model.
        joints_only: True (default, ``J K_joint^-1 g`` of docs/conventions.md): only the arm
            joints deflect, isolator and tyre held rigid. False: every spring deflects.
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
        lin: The linear model (from :func:`platvib.analysis.linear.linearize`).

    Returns:
        The undamped and damped modes, participation and sag.

    Raises:
        UnstableError: K is not positive definite on the free DOFs.
    """
    omega, phi, lam, wide = _solve_modes(lin)
    # rigid vertical motion of the whole chain: the first chain DOF (z_u or z_s) moved by 1
    participation = phi.T @ lin.M_full[_free_index(lin), 0]
    if lam.size and np.any(lam.imag == 0):  # an overdamped mode: pair its two real roots
        damped_hz, zeta = (
            _pair_in_turn(lam)
            if wide  # the eigenvectors of the direct solve are not to be trusted there
            else damped_modes(first_order(None, phi.T @ lin.C @ phi, np.diag(omega**2)))
        )
    else:
        damped_hz, zeta = lam.imag / TWO_PI, -lam.real / np.abs(lam)
    return Modes(
        linear=lin,
        omega=omega,
        shapes=phi,
        eigenvalues=lam,
        participation=participation,
        total_mass=float(lin.M_full[0, 0]),
        damped_hz=damped_hz,
        zeta=zeta,
    )


def _by_frequency(fd: list, zeta: list, wn: list) -> tuple[np.ndarray, np.ndarray]:
    """Damped frequencies and ratios by ascending damped frequency (overdamped modes, at 0,
    first), then ascending ``|lambda|``."""
    fd_a, zeta_a, wn_a = np.array(fd), np.array(zeta), np.array(wn)
    order = np.lexsort((wn_a, fd_a))
    return fd_a[order], zeta_a[order]


def _pair_in_turn(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`damped_modes` from selected eigenvalues alone: the real roots paired in turn."""
    upper = lam[lam.imag > 0]
    roots = np.sort(lam.real[lam.imag == 0])
    fd = list(upper.imag / TWO_PI)
    zeta = list(-upper.real / np.abs(upper))
    wn = list(np.abs(upper))
    for i in range(0, roots.size - 1, 2):
        l1, l2 = float(roots[i]), float(roots[i + 1])
        w = math.sqrt(l1 * l2)
        fd.append(0.0)
        zeta.append(-(l1 + l2) / (2.0 * w))
        wn.append(w)
    return _by_frequency(fd, zeta, wn)


def damped_modes(a: np.ndarray, basis: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One damped frequency [Hz] and damping ratio per mode of a first-order system.

    A complex pair ``lambda, conj(lambda)`` is one mode: ``Im(lambda)/2 pi`` and
    ``-Re(lambda)/|lambda|``. Two real roots ``l1, l2`` are one overdamped mode: frequency 0
    and ``zeta = -(l1 + l2)/(2 sqrt(l1 l2))``; the two roots of a mode are found by the
    undamped mode that dominates their eigenvectors.

    Args:
        a: The 2n x 2n first-order matrix ``[[0, I], [-K~, -C~]]``.
        basis: Maps its displacement coordinates to modal coordinates (``x_modal =
            basis^T x``); None if they are modal already.

    Returns:
        ``(damped_hz, zeta)``, each of length n, by ascending damped frequency (overdamped
        modes first) and then ascending ``|lambda|``.
    """
    n = a.shape[0] // 2
    lam, vec = np.linalg.eig(a)
    real = near_real(lam)
    upper = lam[(lam.imag > 0) & ~real]
    fd = list(upper.imag / TWO_PI)
    zeta = list(-upper.real / np.abs(upper))
    wn = list(np.abs(upper))
    roots = lam.real[real]
    if roots.size:
        disp = vec[:n, real]
        if basis is not None:
            disp = basis.T @ disp
        owner = np.argmax(np.abs(disp), axis=0)
        groups: dict[int, list[float]] = {}
        for o, r in zip(owner, roots):
            groups.setdefault(int(o), []).append(float(r))
        if all(len(g) == 2 for g in groups.values()):
            pairs = list(groups.values())
        else:  # ambiguous ownership: pair the sorted roots in turn
            srt = np.sort(roots)
            pairs = [list(srt[i : i + 2]) for i in range(0, srt.size - 1, 2)]
        for l1, l2 in pairs:
            w = float(np.sqrt(l1 * l2)) if l1 * l2 > 0 else 0.0
            if not w > 0:  # a zero or positive root: not an overdamped mode of a stable model
                from platvib.errors import IllConditionedError

                raise IllConditionedError(
                    f"ill-conditioned: real first-order eigenvalues {l1:.3g} and {l2:.3g} s^-1 "
                    "do not pair into a mode (the spectrum exceeds double precision)",
                    field="q",
                )
            fd.append(0.0)
            zeta.append(-(l1 + l2) / (2.0 * w))
            wn.append(w)
    return _by_frequency(fd, zeta, wn)


_LAPACK: tuple | None = None


def _lapack() -> tuple:
    """scipy's LAPACK wrappers ``(dsygvd, dgeev)``, imported on first use (scipy.linalg
    takes about 0.2 s to import, so the command line pays it only when it computes modes)."""
    global _LAPACK
    if _LAPACK is None:
        from scipy.linalg import lapack

        _LAPACK = (lapack.dsygvd, lapack.dgeev)
    return _LAPACK


def _solve_modes(lin: LinearModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """:func:`solve_matrices` of a linear model."""
    return solve_matrices(lin.M, lin.K, lin.C, lin.free_names, lin.spec.source, lin.gravity)


def solve_matrices(
    m: np.ndarray,
    k: np.ndarray,
    c: np.ndarray,
    names: tuple[str, ...] = (),
    source: str | None = None,
    gravity: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Natural angular frequencies, mass-normalised shapes and damped eigenvalues.

    One LAPACK call each (the fast path of :func:`modes`): ``dsygvd`` solves
    ``K phi = w^2 M phi`` with ``phi^T M phi = I`` (Cholesky and reduction inside); the
    damped eigenvalues are those of the first-order system in modal coordinates
    ``[[0, I], [-Omega^2, -Phi^T C Phi]]`` (similar to ``[[0, I], [-M^-1 K, -M^-1 C]]``),
    from ``dgeev`` without eigenvectors. A spectrum wider than
    :data:`~platvib.analysis.conditioning.FAST_SPREAD` (or a failed or non-positive solve)
    goes to :mod:`platvib.analysis.conditioning`, which solves each end where it is
    accurate, or refuses.

    Args:
        m: Free-DOF mass matrix [kg, kg m^2].
        k: Free-DOF stiffness matrix [N/m, N m/rad].
        c: Free-DOF damping matrix [N s/m, N m s/rad].
        names: Free DOF names, for messages.
        source: Model file, for messages.
        gravity: Whether K holds a gravity stiffness (names the cause of an instability).

    Returns:
        ``(omega, phi, lam, wide)``: ``lam`` the selected damped eigenvalues (as
        :func:`_select`), ``wide`` True when the wide-spectrum path was taken.

    Raises:
        UnstableError: K is not positive definite (resolved).
        IllConditionedError: beyond double precision (the message names the ratio).
    """
    from platvib.analysis import conditioning as cond

    n = m.shape[0]
    if n == 0:
        return np.zeros(0), np.zeros((0, 0)), np.zeros(0, complex), False
    sygvd, geev = _lapack()
    w2, phi, info = sygvd(k, m)
    wide = info != 0 or not w2[0] > 0 or w2[-1] > cond.FAST_SPREAD * w2[0]
    if wide:
        w2, phi = cond.undamped_eigen(m, k, names, source, gravity)
    # a deterministic sign: largest component positive
    cols, a, lwork = _workspace(n)
    signs = np.sign(phi[np.argmax(np.abs(phi), axis=0), cols])
    signs[signs == 0] = 1.0
    phi *= signs
    ct = phi.T @ c @ phi
    if not wide:
        a[n:, :n].flat[:: n + 1] = -w2
        a[n:, n:] = -ct
        wr, wi, _, _, info = geev(a, compute_vl=0, compute_vr=0, lwork=lwork, overwrite_a=1)
        lam = np.linalg.eigvals(first_order(None, ct, np.diag(w2))) if info != 0 else wr + 1j * wi
        mag = np.abs(lam)
        wide = not mag.min() * cond.FAST_SPREAD >= mag.max()
    if wide:
        lam = cond.damped_eigenvalues(w2, ct, source)
    return np.sqrt(w2), phi, _select_fast(lam), wide


_WORK: dict[int, tuple[np.ndarray, np.ndarray, int]] = {}


def _workspace(n: int) -> tuple[np.ndarray, np.ndarray, int]:
    """``arange(n)``, a fresh Fortran-ordered ``[[0, I], [0, 0]]`` of size 2n (``dgeev``
    overwrites it) and ``dgeev``'s optimal workspace size, per n."""
    hit = _WORK.get(n)
    if hit is None:
        from scipy.linalg import lapack

        a = np.zeros((2 * n, 2 * n), order="F")
        a[:n, n:] = np.eye(n)
        lwork = int(lapack.dgeev_lwork(2 * n, compute_vl=0, compute_vr=0)[0])
        hit = _WORK[n] = (np.arange(n), a, max(lwork, 4 * n))
    return hit[0], hit[1].copy(order="F"), hit[2]


_FREE: dict[tuple, list[int]] = {}


def _free_index(lin: LinearModel) -> list[int]:
    """Indices of the free DOFs among all DOFs (cached by the names)."""
    key = (lin.dof_names, lin.free_names)
    idx = _FREE.get(key)
    if idx is None:
        idx = _FREE[key] = [lin.dof_names.index(n) for n in lin.free_names]
    return idx


def _select_fast(lam: np.ndarray) -> np.ndarray:
    """:func:`_select` with fewer temporaries: the same roots kept, ordered by ``Im`` then
    ``|lambda|`` with near-real roots counted as ``Im = 0`` (as :mod:`~platvib.analysis.batch`
    does)."""
    real = near_real(lam)
    keep = (lam.imag > 0) | real
    out = np.where(real, lam.real + 0j, lam)[keep]
    return out[np.lexsort((np.abs(out), out.imag))]


def _unstable(lin: LinearModel, w2_min: float) -> UnstableError:
    return static_instability(w2_min, gravity=lin.gravity, file=lin.spec.source)
