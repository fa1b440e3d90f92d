"""Modes of a linear model: natural frequencies, shapes, damped modes, participation, sag.

Natural frequencies and mass-normalised shapes solve the undamped problem
``K phi = omega^2 M phi`` (by Cholesky reduction to a standard symmetric problem);
the damped modes are the eigenvalues ``lambda`` of the first-order system, with
frequency ``Im(lambda)/2 pi`` and damping ratio ``-Re(lambda)/|lambda|``. Results
check themselves with :meth:`Modes.residual`.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from platvib.analysis import conditioning as cond
from platvib.analysis.linear import LinearModel
from platvib.analysis.statespace import NEAR_REAL_RTOL, first_order, near_real, static_instability
from platvib.constants import TWO_PI
from platvib.errors import UnstableError, deprecated_alias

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
        damped_frequencies_hz: Damped natural frequencies ``Im(lambda)/2 pi`` [Hz], one per
            mode, ascending; an overdamped mode (two real roots) has 0 and comes first.
        damping_ratios: Damping ratios ``-Re(lambda)/|lambda|``, one per mode, in the order
            of ``damped_frequencies_hz``. An overdamped mode with real roots ``l1, l2`` has
            ``zeta = -(l1 + l2) / (2 sqrt(l1 l2))`` (> 1), the ratio of the equivalent
            ``s^2 + 2 zeta omega_n s + omega_n^2``.

    :func:`modes` leaves ``shapes`` (their sign rule), the damped fields of its common case
    and ``participation`` / ``total_mass`` to first read (:class:`_OnFirstRead`): the same
    values, computed when asked for.
    """

    linear: LinearModel
    omega: np.ndarray
    shapes: np.ndarray
    eigenvalues: np.ndarray
    participation: np.ndarray
    total_mass: float
    damped_frequencies_hz: np.ndarray
    damping_ratios: np.ndarray

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies [Hz]."""
        return self.omega / TWO_PI

    #: Deprecated names (one name per quantity): warn, then answer.
    damped_hz = deprecated_alias("damped_hz", "damped_frequencies_hz")
    zeta = deprecated_alias("zeta", "damping_ratios")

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


class _OnFirstRead:
    """A field of :class:`Modes` that :func:`modes` may leave to first read: a non-data
    descriptor, so that a value in the instance (set by the constructor, by :func:`modes` or
    by the first read) is read without it, and a missing one is filled by ``fill(state)``
    (the instance dict) without the cost of a failed lookup and ``__getattr__``."""

    def __init__(self, name: str, fill) -> None:
        self.name, self.fill = name, fill

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        state = obj.__dict__
        if self.fill(state):
            return state[self.name]
        raise AttributeError(f"'Modes' object has no attribute {self.name!r}")


def _fill_shapes(state: dict) -> bool:
    """``shapes`` by the sign rule (each shape's largest component positive, :func:`_sign`)
    on the shapes as the solve gave them (``_unsigned``).

    Safe when two threads read a fresh result at once: the shapes are signed into a new
    array (never in place) and set before the unsigned ones are dropped, so a second reader
    computes the same value or finds it set."""
    raw = state.get("_unsigned")
    if raw is None:
        return "shapes" in state
    state["shapes"] = _sign(raw, copy=True)
    state.pop("_unsigned", None)
    return True


def _fill_damped(state: dict) -> bool:
    """The damped fields of the straight line from its sorted roots (``_roots``), set
    before the roots are dropped (as :func:`_fill_shapes`, for two readers at once)."""
    roots = state.get("_roots")
    if roots is None:
        return "damping_ratios" in state
    state.update(zip(_DAMPED, _damped_fields(*roots)))
    state.pop("_roots", None)
    return True


def _fill_participation(state: dict) -> bool:
    """``participation`` and ``total_mass``: rigid vertical motion of the whole chain (the
    first chain DOF, ``z_u`` or ``z_s``, by 1)."""
    lin = state.get("linear")
    if lin is None or ("shapes" not in state and not _fill_shapes(state)):
        return False
    m_full = lin.M_full
    state["participation"] = state["shapes"].T @ m_full[:, 0][_free_index(lin)]
    state["total_mass"] = float(m_full[0, 0])
    return True


for _name, _fill in [
    ("shapes", _fill_shapes),
    *((name, _fill_damped) for name in ("eigenvalues", "damped_frequencies_hz", "damping_ratios")),
    ("participation", _fill_participation),
    ("total_mass", _fill_participation),
]:
    setattr(Modes, _name, _OnFirstRead(_name, _fill))
del _name, _fill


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

    Without ``reduced``: the solve of :func:`modes` (the same numbers, bit for bit; wide
    spectra through :mod:`~platvib.analysis.conditioning`). With it: the reference path,
    ``eigh`` of the reduced ``L^-1 K L^-T``.

    Args:
        lin: The linear model.
        reduced: ``_reduce(lin)`` if already computed (selects the reference path).

    Raises:
        UnstableError: K is not positive definite on the free DOFs (statically unstable).
    """
    if reduced is None:
        w2, phi, _ = _natural(lin.M, lin.K, lin.free_names, lin.spec.source, lin.gravity)
        return np.sqrt(w2), _sign(phi)
    linv, kt = reduced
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

    The common case (a narrow spectrum, every damped root complex) takes the straight line
    of :func:`_solve`; the rest (an overdamped mode, a wide spectrum) its general path.

    Args:
        lin: The linear model (from :func:`platvib.analysis.linear.linearize`).

    Returns:
        The undamped and damped modes, participation and sag.

    Raises:
        UnstableError: K is not positive definite on the free DOFs.
    """
    fast = _straight(lin.M, lin.K, lin.C)
    if fast is not None:  # the common case (see _straight): the same numbers as _solve's
        result = object.__new__(Modes)  # no __init__: see _trusted in analysis/linear.py
        state = result.__dict__
        state["linear"] = lin
        state["omega"], state["_unsigned"], state["_roots"] = fast
        return result  # shapes, the damped fields, participation on first access
    w2, phi, lam, zeta, wide = _solve(
        lin.M, lin.K, lin.C, lin.free_names, lin.spec.source, lin.gravity
    )
    omega = np.sqrt(w2)
    if zeta is not None:  # every root complex (the common case): one mode per upper root
        damped_hz = lam.imag / TWO_PI
    elif lam.size and np.any(lam.imag == 0):  # an overdamped mode: pair its two real roots
        damped_hz, zeta = (
            _pair_in_turn(lam)
            if wide  # the eigenvectors of the direct solve are not to be trusted there
            else damped_modes(first_order(None, phi.T @ lin.C @ phi, np.diag(w2)))
        )
    else:
        damped_hz, zeta = lam.imag / TWO_PI, -lam.real / np.abs(lam)
    result = object.__new__(Modes)  # no __init__: see _trusted in analysis/linear.py
    result.__dict__.update(
        linear=lin,
        omega=omega,
        _unsigned=phi,
        eigenvalues=lam,
        damped_frequencies_hz=damped_hz,
        damping_ratios=zeta,
    )  # shapes (their sign rule), participation, total_mass on first read (_OnFirstRead)
    return result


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


_SYGVD: list = []


def _sygvd():
    """scipy's LAPACK ``dsygvd`` wrapper, imported on first use (scipy.linalg takes about
    0.2 s to import, so the command line pays it only when it computes modes)."""
    if not _SYGVD:
        from scipy.linalg import lapack

        _SYGVD.append(lapack.dsygvd)
    return _SYGVD[0]


def solve_matrices(
    m: np.ndarray,
    *,
    c: np.ndarray,
    k: np.ndarray,
    names: tuple[str, ...] = (),
    source: str | None = None,
    gravity: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Natural angular frequencies, mass-normalised shapes and damped eigenvalues.

    ``K phi = w^2 M phi`` with ``phi^T M phi = I`` by one LAPACK ``dsygvd`` (Cholesky and
    reduction inside); the damped eigenvalues are those of the first-order system in scaled
    modal coordinates ``(Omega x, x')``, ``[[0, Omega], [-Omega, -Phi^T C Phi]]`` (similar
    to ``[[0, I], [-M^-1 K, -M^-1 C]]``, and balanced: its entries are frequencies), by one
    Eigen real Schur decomposition without vectors. A spectrum wider than
    :data:`~platvib.analysis.conditioning.FAST_SPREAD` (or a failed or non-positive solve)
    goes to :mod:`platvib.analysis.conditioning`, which solves each end where it is
    accurate, or refuses.

    The library's order of the matrices is that of ``M q'' + C q' + K q``; ``c`` and ``k``
    are keyword-only (they were once positional as ``k, c``: a swap must not pass silently).

    Args:
        m: Free-DOF mass matrix [kg, kg m^2].
        c: Free-DOF damping matrix [N s/m, N m s/rad].
        k: Free-DOF stiffness matrix [N/m, N m/rad].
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
    w2, phi, lam, _, wide = _solve(m, k, c, names, source, gravity)
    return np.sqrt(w2), _sign(phi), lam, wide


def _solve(
    m: np.ndarray,
    k: np.ndarray,
    c: np.ndarray,
    names: tuple[str, ...],
    source: str | None,
    gravity: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, bool]:
    """:func:`solve_matrices` with ``w2`` for ``omega`` and, when every first-order root is
    complex (one upper root per mode), their damping ratios ``-Re/|lam|`` (else None); the
    shapes' signs as the solve gave them (:func:`_sign` is the caller's).

    One configuration is a few microseconds of arithmetic and many small array operations,
    whose fixed cost dominates: hence the per-size workspace and the straight line of the
    common case (every root complex, none near-real, a narrow spectrum)."""
    n = m.shape[0]
    if n == 0:
        return np.zeros(0), np.zeros((0, 0)), np.zeros(0, complex), None, False
    w2, phi, wide = _natural(m, k, names, source, gravity)
    if wide:
        ct = phi.T @ c @ phi
        return w2, phi, _select_fast(cond.damped_eigenvalues(w2, ct, source)), None, True
    work = _workspace(n)  # this thread's: the matrix and solver are filled in place
    work.fill(w2, phi, c)
    mu = work.eigenvalues()
    if mu is None:  # no convergence: LAPACK on the unscaled modal matrix
        lam = np.linalg.eigvals(first_order(None, work.corner.copy(), np.diag(w2)))
    else:
        roots = _upper_roots(mu)
        if roots is not None:  # the common case
            lam, _, zeta = _damped_fields(*roots)
            return w2, phi, lam, zeta, False
        lam = np.negative(mu)
    mag = np.abs(lam)
    if not mag.min() * cond.FAST_SPREAD >= mag.max():
        ct = work.corner.copy()
        return w2, phi, _select_fast(cond.damped_eigenvalues(w2, ct, source)), None, True
    return w2, phi, _select_fast(lam), None, False


def _straight(m: np.ndarray, k: np.ndarray, c: np.ndarray) -> tuple | None:
    """The common case of :func:`modes` in as few array operations as it takes, or None
    where it does not hold (then :func:`_solve` runs from the start and decides).

    The same arithmetic as :func:`_solve`'s straight line, operation for operation (so the
    same bits): ``dsygvd`` and the narrow-spectrum test of :func:`_natural`, the Schur solve
    of this thread's :class:`_Workspace`, :func:`_upper_roots`. What differs is the
    bookkeeping: the workspace is found by the thread's id, its methods are written out,
    and ``omega`` is the square root the workspace's fill takes.

    Returns:
        ``(omega, phi, roots)``: ``phi`` before the sign rule, ``roots`` those of
        :func:`_upper_roots` (:func:`_damped_fields` gives the damped fields), or None.
    """
    n = m.shape[0]
    table = _WORK if _get_ident() == _MAIN_ID else _LOCAL.__dict__.get("work", {})
    work = table.get(n)
    if work is None:
        if n == 0:
            return None
        work = _workspace(n)
    w2, phi, info = (_SYGVD[0] if _SYGVD else _sygvd())(k, m)
    low = w2[0]
    if info != 0 or not low > 0 or w2[-1] > cond.FAST_SPREAD * low:
        return None
    # work.fill(w2, phi, c) and work.eigenvalues(), written out (two calls less)
    omega = np.sqrt(w2, out=work.lower)
    np.negative(omega, out=work.upper)
    work.corner[...] = phi.T.dot(c).dot(phi)
    omega = omega.copy()
    solver = work.solver
    solver.compute(work.matrix, False)
    if solver.info() != work.success:
        return None
    roots = _upper_roots(solver.eigenvalues())
    if roots is None:
        return None
    return omega, phi, roots


#: The fields of :class:`Modes` that :func:`_damped_fields` gives, in its order.
_DAMPED = ("eigenvalues", "damped_frequencies_hz", "damping_ratios")


def _upper_roots(mu: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The common case of the Schur solve's ``2n`` eigenvalues ``mu = -lambda`` (see
    :class:`_Workspace`; every root finite, complex and none near-real, a narrow spectrum):
    ``(x, |x|)``, ``x`` the upper roots ``lambda`` of the pairs as ``Im + i (-Re)``, by
    ascending ``Im``, then ``|lambda|`` (as :func:`_select_fast`); else None.

    Eigen, as LAPACK, lists the upper member of a complex pair first, so the odd entries of
    ``mu`` are the conjugates of ``-lambda``'s upper roots: ``x = i conj(-lambda) = Im +
    i (-Re)`` holds each upper root as ``(Im, -Re)``, whose complex sort (real part, then
    imaginary) is the order by ``Im``, then ``|lambda|`` (equal ``Im``, ``-Re >= 0``), and
    ``lambda = i x``. A real root (an overdamped mode) or a lower member among them has
    ``Im <= 0`` there (the last real root of ``2n`` sits at an odd place), and is refused
    by the test of ``Im / |lambda|``; the tests run on lists (numpy's reductions cost more
    than the comparisons on a few numbers)."""
    x = mu[1::2] * 1j
    x.sort()
    mag = np.abs(x)
    im = x.real
    ratio, size = (im / mag).tolist(), mag.tolist()
    if not (
        math.isfinite(sum(size))  # every |lambda| finite (and > 0, below): every ratio too
        and min(ratio) > NEAR_REAL_RTOL
        and min(size) * cond.FAST_SPREAD >= max(size)
    ):
        return None
    return x, mag


def _damped_fields(x: np.ndarray, mag: np.ndarray) -> tuple[np.ndarray, ...]:
    """The upper roots ``lambda = i x`` [1/s], their damped frequencies ``Im / 2 pi`` [Hz]
    and damping ratios ``-Re / |lambda|`` from :func:`_upper_roots`' ``(x, |x|)``."""
    return x * 1j, x.real / TWO_PI, x.imag / mag


def _natural(
    m: np.ndarray, k: np.ndarray, names: tuple[str, ...], source: str | None, gravity: bool
) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(w2, phi, wide)``: ``K phi = w2 M phi`` by ``dsygvd`` (``phi^T M phi = I``), or by
    :func:`~platvib.analysis.conditioning.undamped_eigen` when the spectrum is wide
    (``wide`` True); the shapes' signs as the solve gave them (see :func:`_sign`)."""
    if m.shape[0] == 0:
        return np.zeros(0), np.zeros((0, 0)), False
    w2, phi, info = (_SYGVD[0] if _SYGVD else _sygvd())(k, m)
    wide = info != 0 or not w2[0] > 0 or w2[-1] > cond.FAST_SPREAD * w2[0]
    if wide:
        w2, phi = cond.undamped_eigen(m, k, names, source, gravity)
    return w2, phi, wide


def _sign(phi: np.ndarray, copy: bool = False) -> np.ndarray:
    """The deterministic sign of the shapes, in place (``copy``: into a new array): each
    column's largest component positive (the first of equal ones). The damped eigenvalues
    do not depend on it (a sign flip ``S`` of the shapes is the similarity ``diag(S, S)``
    of the modal first-order matrix), so they are computed from the shapes as the solve
    gave them and the rule runs where the shapes are read (:class:`Modes`,
    :func:`undamped`, :func:`solve_matrices`)."""
    if not phi.size:
        return phi
    cols = _COLS.get(phi.shape[1])
    if cols is None:
        cols = _COLS[phi.shape[1]] = np.arange(phi.shape[1])
    sign = np.copysign(1.0, phi[np.abs(phi).argmax(0), cols])
    if copy:
        return phi * sign
    phi *= sign
    return phi


_COLS: dict[int, np.ndarray] = {}


class _Workspace:
    """Per free-DOF count: the scaled first-order matrix with its Eigen solver, filled in
    place (off-diagonal zeros stay zero). One per thread (see :func:`_workspace`).

    The matrix is ``-[[0, Omega], [-Omega, -Phi^T C Phi]] = [[0, -Omega], [Omega, Phi^T C
    Phi]]``, the modal first-order matrix negated: its eigenvalues are ``mu = -lambda``
    (:func:`_upper_roots` reads them so), and ``Phi^T C Phi`` is written in place as it is
    computed, without a negation."""

    def __init__(self, n: int) -> None:
        import eigenpy  # Pinocchio's own bindings of Eigen (installed with it)

        size = 2 * n
        self.matrix = np.zeros((size, size))
        flat = self.matrix.reshape(-1)
        step = size + 1
        self.upper = flat[n : n + n * step : step]  # the diagonal of block (0, 1): -Omega
        self.lower = flat[n * size : n * size + n * step : step]  # of block (1, 0): Omega
        self.corner = self.matrix[n:, n:]
        self.solver = eigenpy.EigenSolver(size)
        self.success = eigenpy.ComputationInfo.Success

    def fill(self, w2: np.ndarray, phi: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Fill the matrix for a model; returns ``omega``.

        Args:
            w2: Squared natural angular frequencies (the diagonal of ``Omega^2``) [1/s^2].
            phi: Mass-normalised shapes.
            c: Damping matrix [N s/m, N m s/rad] (``Phi^T C Phi`` the modal one [1/s]).
        """
        omega = np.sqrt(w2, out=self.lower)
        np.negative(omega, out=self.upper)
        self.corner[...] = phi.T.dot(c).dot(phi)  # ndarray.dot: less dispatch than matmul's
        return omega.copy()

    def eigenvalues(self) -> np.ndarray | None:
        """The 2n eigenvalues ``mu = -lambda`` of the filled matrix, or None without
        convergence."""
        solver = self.solver
        solver.compute(self.matrix, False)
        return solver.eigenvalues() if solver.info() == self.success else None


_LOCAL = threading.local()
_WORK: dict[int, _Workspace] = {}
_MAIN_ID = threading.main_thread().ident
_get_ident = threading.get_ident


def _workspace(n: int) -> _Workspace:
    """This thread's :class:`_Workspace` for ``n`` free DOFs (``_WORK`` holds the main
    thread's; other threads keep theirs in :data:`_LOCAL`)."""
    if threading.current_thread() is threading.main_thread():
        table = _WORK
    else:
        table = _LOCAL.__dict__.setdefault("work", {})
    hit = table.get(n)
    if hit is None:
        hit = table[n] = _Workspace(n)
    return hit


_FREE: dict[tuple, np.ndarray] = {}


def _free_index(lin: LinearModel) -> np.ndarray:
    """Indices of the free DOFs among all DOFs (cached by the names)."""
    key = (lin.dof_names, lin.free_names)
    idx = _FREE.get(key)
    if idx is None:
        idx = _FREE[key] = np.array([lin.dof_names.index(n) for n in lin.free_names], np.intp)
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
