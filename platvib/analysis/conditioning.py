"""Eigenproblems whose spectrum spans many orders of magnitude, solved to relative accuracy.

A backward-stable solver of ``K phi = w^2 M phi`` (Cholesky reduction + QR) gets every
eigenvalue to an absolute error of about ``eps * w2_max``: a mode ``w2_max / w2 = 1e12``
below the stiffest one keeps four digits, one at ``1e16`` none (a soft joint on a stiff
arm, a near-massless link). Here both ends are solved where they are large:

- the problem scaled by the diagonal of ``M`` (``Ms = D M D``, ``Ks = D K D``, unit mass
  diagonal) as ``Ks y = w2 Ms y``: accurate for the stiff modes;
- its reciprocal ``Ms z = (1 / w2) Ks z`` (needs ``K`` positive definite, which a Cholesky
  factorisation of the scaled ``K`` decides): accurate for the soft modes;

and the spectrum is split where the larger of the two error estimates
``eps * (spread on each side)`` is least. The damped (first-order) eigenvalues are treated
alike: ``[[0, I], [-W, -Ct]]`` for the large ones, the reversed polynomial
``mu = 1 / lambda``, ``[[0, I], [-W^-1, -W^-1 Ct]]``, for the small ones. What is still
beyond double precision after that is refused (:class:`~platvib.errors.IllConditionedError`,
naming the ratio), never returned wrong; a positive definite ``K`` is never called unstable.

Well-conditioned problems (spread below :data:`FAST_SPREAD`) never come here: the fast path
of :mod:`platvib.analysis.modes` solves them directly.
"""

from __future__ import annotations

import numpy as np

from platvib.analysis.statespace import first_order, static_instability
from platvib.errors import IllConditionedError

__all__ = [
    "FAST_SPREAD",
    "RTOL",
    "damped_eigenvalues",
    "undamped_eigen",
    "wide_rows",
]

EPS = float(np.finfo(float).eps)
#: Spread ``w2_max / w2_min`` (or ``|lambda|_max / |lambda|_min``, the balanced first-order
#: matrix having a norm of about ``|lambda|_max``) below which one direct solve is accurate to
#: about ``n eps FAST_SPREAD`` (1e-9) and this module is not needed.
FAST_SPREAD = 1e6
#: Largest estimated relative error of an eigenvalue that is returned (else a refusal).
RTOL = 1e-8


def wide_rows(w2: np.ndarray, lam: np.ndarray | None = None) -> np.ndarray:
    """Rows of a batch whose spectrum one direct solve does not resolve (or not positive).

    Args:
        w2: Squared natural angular frequencies per row, ascending, ``(N, n)`` [1/s^2].
        lam: First-order eigenvalues per row ``(N, 2n)``, or None.

    Returns:
        Their indices: ``w2_min <= 0`` or a spread above :data:`FAST_SPREAD`.
    """
    if w2.shape[1] == 0:
        return np.zeros(0, dtype=int)
    wide = ~(w2[:, 0] > 0) | (w2[:, -1] > FAST_SPREAD * w2[:, 0])
    if lam is not None and lam.shape[1]:
        mag = np.abs(lam)
        wide |= ~(mag.min(axis=1) * FAST_SPREAD >= mag.max(axis=1))
    return np.flatnonzero(wide)


def _error_factor(n: int) -> float:
    """Relative error per unit of spread: ``n eps`` (the tests check it against 60 digits)."""
    return max(n, 1) * EPS


def _split(
    lo: np.ndarray, hi: np.ndarray, gaps: np.ndarray, lo_factor: float = 1.0, hi_factor: float = 1.0
) -> tuple[int, float]:
    """Where to split an ascending spectrum between two solutions of it.

    Args:
        lo: Magnitudes from the solution that is accurate at the low end, ascending.
        hi: Magnitudes from the solution that is accurate at the high end, ascending.
        gaps: Allowed split positions (0 and ``len`` always are).
        lo_factor, hi_factor: Condition numbers that multiply each side's spread.

    Returns:
        ``(s, spread)``: take ``lo[:s]`` and ``hi[s:]``; ``spread`` is the larger of the two
        sides' ratios (relative error ``~ eps * spread``).
    """
    n = lo.size
    best, best_spread = 0, np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        for s in gaps:
            low_side = lo_factor * lo[s - 1] / lo[0] if s > 0 else 1.0
            high_side = hi_factor * hi[-1] / hi[s] if s < n else 1.0
            if not (hi[s] > 0 if s < n else True):
                high_side = np.inf
            spread = max(low_side, high_side)
            if spread < best_spread:
                best, best_spread = int(s), float(spread)
    return best, best_spread


def _ratio_text(x: float) -> str:
    return f"{x:.0e}".replace("e+", "e")


def undamped_eigen(
    m: np.ndarray,
    k: np.ndarray,
    names: tuple[str, ...] = (),
    source: str | None = None,
    gravity: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """``K phi = w^2 M phi`` to relative accuracy over a wide spectrum.

    Args:
        m: Mass matrix (symmetric).
        k: Stiffness matrix (symmetric).
        names: DOF names, for messages.
        source: Model file, for messages.
        gravity: Whether K holds a gravity stiffness (for the message of an instability).

    Returns:
        ``(w2, phi)``: squared natural angular frequencies ascending [1/s^2], shapes with
        ``phi^T M phi = I`` (signs as they come).

    Raises:
        UnstableError: ``K`` is not positive definite and a negative eigenvalue is resolved.
        IllConditionedError: the mass matrix is singular to double precision, or the spectrum
            spans more than double precision resolves, or ``K`` is singular to it.
    """
    from scipy.linalg import lapack

    n = m.shape[0]
    names = names or tuple(f"dof{i + 1}" for i in range(n))
    fac = _error_factor(n)
    d, ms, ks, cond_m = _scaled_by_mass(m, k, names, source)
    w2s, ys, info = lapack.dsygvd(ks, ms)
    if info != 0:
        raise IllConditionedError(
            "ill-conditioned: the eigensolver did not converge", file=source, field="q"
        )
    cond_k = _stiffness_condition(ks)
    if cond_k is None:
        # K is not positive definite to working precision: unstable if resolved, else refuse
        if w2s[0] < -10.0 * fac * abs(w2s[-1]):  # beyond the solver's absolute error
            raise static_instability(w2s[0], gravity=gravity, file=source)
        raise IllConditionedError(
            f"ill-conditioned: the stiffness matrix is singular to double precision "
            f"(smallest eigenvalue {w2s[0]:.3g} s^-2 against {w2s[-1]:.3g} s^-2, "
            f"ratio {_ratio_text(abs(w2s[-1] / w2s[0])) if w2s[0] else 'inf'})",
            file=source,
            field="q",
        )
    mu, zs, info = lapack.dsygvd(ms, ks)  # Ms z = mu Ks z, mu = 1 / w2
    if info != 0:
        raise IllConditionedError(
            "ill-conditioned: the reciprocal eigenproblem did not converge", file=source, field="q"
        )
    # its small mu (stiff modes) may be lost to rounding, even <= 0: they are never used
    mu = mu[::-1]
    with np.errstate(divide="ignore"):
        w2f = np.where(mu > 0, 1.0 / mu, np.inf)  # ascending
    zf = zs[:, ::-1] * np.sqrt(np.where(mu > 0, w2f, 0.0))[None, :]  # z^T Ms z = 1
    # errors: eps * spread on each side, times the condition of the scaled matrix it inverts
    s, spread = _split(w2f, w2s, np.arange(n + 1), cond_k, cond_m)
    if fac * spread > RTOL:
        raise IllConditionedError(
            f"ill-conditioned: the natural frequencies squared span ratio "
            f"{_ratio_text(w2s[-1] / w2f[0])} (stiffness-to-mass ratios of the DOFs), "
            "more than double precision resolves",
            file=source,
            field="q",
        )
    w2 = np.concatenate([w2f[:s], w2s[s:]])
    y = np.concatenate([zf[:, :s], ys[:, s:]], axis=1)
    return w2, y * d[:, None]


def _scaled_by_mass(
    m: np.ndarray, k: np.ndarray, names: tuple[str, ...], source: str | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``D = diag(M)^-1/2``, ``D M D``, ``D K D`` and the condition number of ``D M D``.

    Raises:
        IllConditionedError: M is singular (a DOF that moves no mass, or two DOFs that move
            the same), or so near it that the reduction loses more than :data:`RTOL`.
    """
    from scipy.linalg import lapack

    m_diag = np.diag(m).copy()
    if not np.all(m_diag > 0) or not np.all(np.isfinite(m)):
        bad = [names[i] for i in np.flatnonzero(~(m_diag > 0))]
        raise IllConditionedError(
            f"ill-conditioned: the mass matrix is singular: {', '.join(bad) or 'a DOF'} "
            "moves no mass or inertia",
            file=source,
            field="q",
        )
    d = 1.0 / np.sqrt(m_diag)
    ms = m * d[:, None] * d[None, :]
    ks = k * d[:, None] * d[None, :]
    ms = 0.5 * (ms + ms.T)
    ks = 0.5 * (ks + ks.T)
    _, info = lapack.dpotrf(ms)
    m_eig = np.linalg.eigvalsh(ms)
    if info != 0 or _error_factor(m.shape[0]) * m_eig[-1] > RTOL * m_eig[0]:
        ratio = m_eig[-1] / m_eig[0] if m_eig[0] > 0 else np.inf
        null = np.linalg.eigh(ms)[1][:, 0]
        who = [names[i] for i in np.flatnonzero(np.abs(null) > 0.3)]
        raise IllConditionedError(
            f"ill-conditioned: the mass matrix is singular to double precision (its scaled "
            f"eigenvalues span ratio {_ratio_text(ratio)}; the motion {'+'.join(who)} moves "
            "almost no mass: massless links on coaxial joints?)",
            file=source,
            field="q",
        )
    return d, ms, ks, float(m_eig[-1] / m_eig[0])


def _stiffness_condition(ks: np.ndarray) -> float | None:
    """Condition number of K scaled by its own diagonal, or None if K is not positive
    definite (a Cholesky factorisation decides: it is invariant to that scaling)."""
    from scipy.linalg import lapack

    k_diag = np.diag(ks)
    if not np.all(k_diag > 0):
        return None
    e = 1.0 / np.sqrt(k_diag)
    kss = ks * e[:, None] * e[None, :]
    _, info = lapack.dpotrf(kss)
    k_eig = np.linalg.eigvalsh(kss)
    if info != 0 or not k_eig[0] > 0:
        return None
    return float(k_eig[-1] / k_eig[0])


def damped_eigenvalues(w2: np.ndarray, ct: np.ndarray, source: str | None = None) -> np.ndarray:
    """All 2n eigenvalues of ``lambda^2 I + lambda Ct + diag(w2)`` to relative accuracy.

    Args:
        w2: Squared natural angular frequencies (positive) [1/s^2].
        ct: Modal damping matrix ``Phi^T C Phi`` [1/s].
        source: Model file, for messages.

    Raises:
        IllConditionedError: the eigenvalues span more than double precision resolves.
    """
    n = w2.size
    lam_s = np.linalg.eigvals(first_order(None, ct, np.diag(w2)))
    winv = 1.0 / w2  # the reciprocal problem mu = 1/lambda: mu^2 + mu W^-1 Ct + W^-1 = 0
    mu = np.linalg.eigvals(first_order(None, winv[:, None] * ct, np.diag(winv)))
    if np.any(mu == 0):
        raise IllConditionedError(
            "ill-conditioned: a damped eigenvalue is unresolved", file=source, field="q"
        )
    lam_r = 1.0 / mu
    lam_s = lam_s[np.argsort(np.abs(lam_s), kind="stable")]
    lam_r = lam_r[np.argsort(np.abs(lam_r), kind="stable")]
    mag_s, mag_r = np.abs(lam_s), np.abs(lam_r)
    # never split a complex pair: only where the magnitudes differ
    gaps = [0, 2 * n] + [
        s
        for s in range(1, 2 * n)
        if mag_r[s] > mag_r[s - 1] * (1 + 1e-6) and mag_s[s] > mag_s[s - 1] * (1 + 1e-6)
    ]
    s, spread = _split(mag_r, mag_s, np.array(sorted(set(gaps))))
    if _error_factor(n) * spread > RTOL:
        raise IllConditionedError(
            f"ill-conditioned: the damped eigenvalues span ratio "
            f"{_ratio_text(mag_r[-1] / mag_r[0])}, more than double precision resolves",
            file=source,
            field="q",
        )
    return np.concatenate([lam_r[:s], lam_s[s:]])
