"""The first-order (state-space) form of ``M q'' + C q' + K q = f``, and its eigenvalue rules.

One home for three rules every analysis shares:

- :func:`first_order`: ``A = [[0, I], [-M^-1 K, -M^-1 C]]`` (batched over leading axes);
- :data:`NEAR_REAL_RTOL` and :func:`near_real`: an eigenvalue whose imaginary part is within
  ``1e-9 |lambda|`` of zero is real (an overdamped root, not half of a complex pair);
- :func:`static_instability`: the one message for a stiffness that is not positive definite
  (no static equilibrium, no modes, no steady-state response), and :func:`check_stable`, the
  one test of a linear model that raises it.
"""

from __future__ import annotations

import numpy as np

from platvib.errors import UnstableError

__all__ = [
    "NEAR_REAL_RTOL",
    "check_stable",
    "first_order",
    "near_real",
    "static_instability",
]

#: Relative tolerance below which ``|Im(lambda)|`` counts as zero (``|Im| <= tol |lambda|``).
NEAR_REAL_RTOL = 1e-9


def first_order(M: np.ndarray | None, C: np.ndarray, K: np.ndarray) -> np.ndarray:
    """The first-order matrix ``A = [[0, I], [-M^-1 K, -M^-1 C]]`` of ``M q'' + C q' + K q``.

    Args:
        M: Mass matrix ``(..., n, n)`` [kg, kg m^2], or None for the identity (modal or
            mass-reduced coordinates, where ``K`` and ``C`` are already ``M^-1/2 K M^-1/2``...).
        C: Damping matrix ``(..., n, n)`` [N s/m, N m s/rad].
        K: Stiffness matrix ``(..., n, n)`` [N/m, N m/rad].

    Returns:
        ``A``, shape ``(..., 2n, 2n)`` [1/s, 1/s^2], for the state ``(q, q')``.
    """
    K = np.asarray(K, dtype=float)
    C = np.asarray(C, dtype=float)
    n = K.shape[-1]
    lead = np.broadcast_shapes(K.shape[:-2], C.shape[:-2])
    if M is not None:
        M = np.asarray(M, dtype=float)
        lead = np.broadcast_shapes(lead, M.shape[:-2])
        mk = np.linalg.solve(M, np.broadcast_to(K, lead + (n, n)))
        mc = np.linalg.solve(M, np.broadcast_to(C, lead + (n, n)))
    else:
        mk, mc = K, C
    a = np.zeros(lead + (2 * n, 2 * n))
    a[..., :n, n:] = np.eye(n)
    a[..., n:, :n] = -mk
    a[..., n:, n:] = -mc
    return a


def near_real(lam: np.ndarray) -> np.ndarray:
    """Mask of the eigenvalues that are real to :data:`NEAR_REAL_RTOL` (``|Im| <= tol |lambda|``).

    Args:
        lam: Eigenvalues [1/s], any shape.

    Returns:
        Boolean array of the same shape.
    """
    lam = np.asarray(lam)
    return np.abs(lam.imag) <= NEAR_REAL_RTOL * np.maximum(np.abs(lam), 1e-300)


def static_instability(
    lowest: float, *, gravity: bool, file: str | None = None, where: str = "the configuration"
) -> UnstableError:
    """The error for a stiffness matrix that is not positive definite on the free DOFs.

    Args:
        lowest: The lowest eigenvalue found (of ``K`` [N/m], or of ``M^-1 K`` [s^-2]), <= 0.
        gravity: Whether the model has gravity (its stiffness can exceed the springs' and make
            ``K`` indefinite; without gravity an indefinite ``K`` means the springs are wrong).
        file: The model file, for the message.
        where: What is unstable ("the configuration", "configuration 'home'", ...).

    Returns:
        An :class:`~platvib.errors.UnstableError` to raise (field ``q``).
    """
    cause = (
        "the gravity stiffness exceeds the springs"
        if gravity
        else "the springs are not positive definite"
    )
    return UnstableError(
        f"{where} is statically unstable: the stiffness matrix has the eigenvalue "
        f"{lowest:.6g} ({cause}); it has no static equilibrium, modes or steady-state response",
        file=file,
        field="q",
    )


def check_stable(lin, where: str = "the configuration") -> None:
    """Refuse a statically unstable linear model: it has no steady-state response, and no mode
    of it decays.

    Args:
        lin: The linear model (:class:`~platvib.analysis.linear.LinearModel`); the answer is
            kept in its cache.
        where: What is unstable, for the message (as :func:`static_instability`).

    Raises:
        UnstableError: K is not positive definite on the free DOFs.
    """
    if lin._cache.get("stable"):
        return
    try:
        np.linalg.cholesky(lin.K)
    except np.linalg.LinAlgError:
        lowest = float(np.linalg.eigvalsh(lin.K)[0])
        raise static_instability(
            lowest, gravity=lin.gravity, file=lin.spec.source, where=where
        ) from None
    lin._cache["stable"] = True
