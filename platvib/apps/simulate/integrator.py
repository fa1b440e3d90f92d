"""The exponential integrator: phi functions and polynomial quadrature weights.

The linear part ``z' = A z + B u`` is integrated exactly by the matrix exponential; the
input, interpolated by a polynomial over each step, and the nonlinear remainder (an
exponential Adams-Bashforth history) enter through the weights of :func:`weights`.
:class:`ExponentialRK4` is the one-step alternative (any step length, an error estimate and
dense output) for a linear part that changes along the run: the drive simulator's.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "INPUT_NODES",
    "ExponentialRK4",
    "MAX_RUN_BYTES",
    "MAX_SINESTREAM_STEPS",
    "bytes_per_step",
    "phi_functions",
    "phi_scalar",
    "weights",
]


def phi_functions(a: np.ndarray, h: float, order: int) -> list[np.ndarray]:
    """``[phi_0(hA), ..., phi_order(hA)]`` by one matrix exponential of an augmented matrix.

    ``phi_0(Z) = e^Z``, ``phi_k(Z) = int_0^1 e^((1-s) Z) s^(k-1) / (k-1)! ds``.

    Args:
        a: State matrix.
        h: Step [s].
        order: Highest phi function wanted.
    """
    from scipy.linalg import expm

    n = a.shape[0]
    big = np.zeros((n * (order + 1), n * (order + 1)))
    big[:n, :n] = h * a
    for k in range(order):
        big[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n] = np.eye(n)
    ex = expm(big)
    return [ex[:n, k * n : (k + 1) * n] for k in range(order + 1)]


def weights(phis: list[np.ndarray], h: float, nodes: Sequence[float]) -> list[np.ndarray]:
    """Weights ``W_i`` with ``int_0^h e^(A(h-s)) p(s) ds = sum_i W_i p(nodes_i h)`` for the
    polynomial p through the nodes (in units of h): ``sum_j Vinv[j, i] h j! phi_{j+1}``.

    Args:
        phis: ``[phi_0(hA), ...]`` of :func:`phi_functions`.
        h: Step [s].
        nodes: Interpolation nodes in units of the step.
    """
    nodes = np.asarray(nodes, dtype=float)
    vinv = np.linalg.inv(np.vander(nodes, increasing=True))
    ints = [h * math.factorial(j) * phis[j + 1] for j in range(nodes.size)]
    return [sum(vinv[j, i] * ints[j] for j in range(nodes.size)) for i in range(nodes.size)]


#: Memory budget of the arrays of one :meth:`Simulator.run` [bytes].
MAX_RUN_BYTES = 1.0e9

#: Most integration steps of one :func:`sinestream` over all its frequencies: ~6 min of
#: the nonlinear dynamics at the ~19 us per step of the default 100-point 1-100 Hz grid of
#: the built-in model (2.8e5 steps, 5 s).
MAX_SINESTREAM_STEPS = 20_000_000


def bytes_per_step(n: int, outputs: int) -> int:
    """Upper estimate of the memory of one step of :meth:`Simulator.run` [bytes].

    Per step: the input on the fine grid (3 sub-steps, with the excitation's temporaries),
    the forced term and the state (``2n`` each, with a temporary), the outputs and the
    tool displacement. Measured peak (tracemalloc): 432 B for n = 7, estimate 656 B.

    Args:
        n: Free DOFs.
        outputs: Recorded outputs.
    """
    return 8 * (4 * 2 * n + 24 + outputs)


#: Input interpolation nodes over a step (units of the step): a cubic.
INPUT_NODES = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)


def phi_scalar(z: np.ndarray, order: int) -> list[np.ndarray]:
    """``[phi_0(z), ..., phi_order(z)]`` elementwise for complex ``z``: ``phi_order`` by its
    series ``sum_j z^j / (j + order)!`` where ``|z| < 1`` (no cancellation) and by
    ``(e^z - sum_(j<order) z^j / j!) / z^order`` elsewhere, the others by the stable upward
    recurrence ``phi_(k-1) = z phi_k + 1/(k-1)!``.

    Args:
        z: Points (any shape, complex).
        order: Highest phi function wanted.
    """
    z = np.asarray(z, dtype=complex)
    flat = z.ravel().tolist()  # a few points: scalar arithmetic is the fastest
    series_c = [1.0 / math.factorial(order + j) for j in range(21)]
    head_c = [1.0 / math.factorial(j) for j in range(order)]
    rows = []
    for x in flat:
        if abs(x) < 1.0:  # Horner: 21 terms, |z|^20 / 20! < 1e-18
            top = series_c[20]
            for c in series_c[19::-1]:
                top = top * x + c
        else:
            head = 0.0
            for c in head_c[::-1]:
                head = head * x + c
            top = (cmath.exp(x) - head) / x**order
        col = [top]
        for k in range(order, 1, -1):
            col.append(x * col[-1] + head_c[k - 1])
        col.append(cmath.exp(x))
        rows.append(col[::-1])
    table = np.array(rows, dtype=complex).reshape(z.shape + (order + 1,))
    return [table[..., k] for k in range(order + 1)]


class ExponentialRK4:
    """Cox-Matthews exponential Runge-Kutta (ETDRK4) for ``z' = L z + [0; N(t, z)]``.

    ``z = (position, velocity)`` of ``2n`` entries; the remainder ``N`` (``n`` entries) acts on
    the velocity rows only. The linear part ``L`` is integrated exactly (its phi functions
    from one eigen-decomposition, valid for every step length; by the matrix exponential of
    :func:`phi_functions` when the eigenvectors are ill conditioned), so no mode of ``L``
    limits the step. One step::

        a  = E2 z + Q N0                   E2 = e^(hL/2), Q = h/2 phi_1(hL/2)
        b  = E2 z + Q N(t + h/2, a)
        c  = E2 a + Q (2 N(t + h/2, b) - N0)
        z+ = E z + h (f1 N0 + 2 f2 (Na + Nb) + f3 Nc)
        f1 = phi_1 - 3 phi_2 + 4 phi_3, f2 = phi_2 - 2 phi_3, f3 = 4 phi_3 - phi_2   (hL)

    and its error estimate the embedded third-order solution that takes ``N(t + h, z+)`` (the
    next step's ``N0``) in place of ``Nc`` (weights 1/6, 1/3, 1/3, 0, 1/6 in the non-stiff
    limit): ``err = h f3 (Nc - N(t + h, z+))``, the error of the lower order, an upper
    estimate of the step's.

    Args:
        n: Entries of the position (and of the velocity).
    """

    #: Eigenvector condition number above which the phi functions come from ``expm``.
    MAX_CONDITION = 1e8

    def __init__(self, n: int):
        self.n = n
        self._eig = None
        self._lin: np.ndarray | None = None
        self._cache: dict = {}
        self.last: tuple | None = None

    def set_linear(self, lin: np.ndarray) -> None:
        """Take ``L`` (``2n x 2n``) as the exact part from now on.

        Args:
            lin: The linear part [1/s, 1/s^2].
        """
        self._lin = np.array(lin, dtype=float)
        self._cache.clear()
        lam, vec = np.linalg.eig(self._lin)
        try:
            inv = np.linalg.inv(vec)
        except np.linalg.LinAlgError:
            inv = None
        cond = np.inf if inv is None else np.abs(vec).sum(0).max() * np.abs(inv).sum(0).max()
        self._eig = (lam, vec, inv) if cond <= self.MAX_CONDITION else None

    def coefficients(self, h: float) -> tuple:
        """``(E, E2, Q, F1, F2, F3)`` of a step (``Q`` and ``F*`` their velocity columns,
        ``F1 = h f1``, ``F2 = 2 h f2``, ``F3 = h f3``); cached per step length.

        Args:
            h: Step [s].
        """
        # to 1e-15 s: the steps of a uniform grid, equal but for their last bits, share them
        h = key = round(float(h), 15)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        n = self.n
        if self._eig is not None:
            lam, vec, inv = self._eig
            p_full = phi_scalar(h * lam, 3)
            p_half = phi_scalar(0.5 * h * lam, 1)

            def mat(d, cols=slice(None)):
                return (vec * d) @ inv[:, cols]

            f1 = p_full[1] - 3.0 * p_full[2] + 4.0 * p_full[3]
            f2 = p_full[2] - 2.0 * p_full[3]
            f3 = 4.0 * p_full[3] - p_full[2]
            v = slice(n, 2 * n)
            out = [mat(p_full[0]), mat(p_half[0]), mat(0.5 * h * p_half[1], v)]
            out += [mat(h * f1, v), mat(2.0 * h * f2, v), mat(h * f3, v)]
            out = tuple(np.ascontiguousarray(m.real) for m in out)
        else:
            ph = phi_functions(self._lin, h, 3)
            hh = phi_functions(self._lin, 0.5 * h, 1)
            v = slice(n, 2 * n)
            f1 = ph[1] - 3.0 * ph[2] + 4.0 * ph[3]
            f2 = ph[2] - 2.0 * ph[3]
            f3 = 4.0 * ph[3] - ph[2]
            out = (ph[0], hh[0], 0.5 * h * hh[1][:, v], h * f1[:, v], 2 * h * f2[:, v],
                   h * f3[:, v])  # fmt: skip
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[key] = out
        return out

    def step(self, t: float, z: np.ndarray, h: float, n0: np.ndarray, remainder):
        """One step from ``(t, z)`` with ``n0 = N(t, z)``.

        Args:
            t: Time [s].
            z: State.
            h: Step [s].
            n0: The remainder at ``(t, z)``.
            remainder: ``(t, z) -> N``.

        Returns:
            ``(z+, N(t + h, z+), err)``: the new state, its remainder, the error estimate.
        """
        e, e2, q, f1, f2, f3 = self.coefficients(h)
        e2z = e2 @ z
        a = e2z + q @ n0
        na = remainder(t + 0.5 * h, a)
        b = e2z + q @ na
        nb = remainder(t + 0.5 * h, b)
        c = e2 @ a + q @ (2.0 * nb - n0)
        nc = remainder(t + h, c)
        z1 = e @ z + f1 @ n0 + f2 @ (na + nb) + f3 @ nc
        n1 = remainder(t + h, z1)
        self.last = (z, h, n0, na + nb, nc)
        return z1, n1, f3 @ (nc - n1)

    def dense(self, theta: float) -> np.ndarray:
        """The state at ``t + theta h`` within the last step (third order: the weights
        ``b1 = theta phi_1 - 3 theta^2 phi_2 + 4 theta^3 phi_3``, ``b2 = b3 = 2 theta^2 phi_2 -
        4 theta^3 phi_3``, ``b4 = 4 theta^3 phi_3 - theta^2 phi_2`` at ``theta h L`` meet the
        conditions ``sum b = theta phi_1``, ``sum b c = theta^2 phi_2``, ``sum b c^2 / 2 =
        theta^3 phi_3``; at ``theta = 1`` they are the step's).

        Args:
            theta: Fraction of the step, in [0, 1].
        """
        z, h, n0, nab, nc = self.last
        # theta to 12 digits: the outputs of a uniform grid share the cached weights
        e, b1, b2, b4 = self._dense_coefficients(h, round(float(theta), 12))
        return e @ z + b1 @ n0 + b2 @ nab + b4 @ nc

    def _dense_coefficients(self, h: float, theta: float) -> tuple:
        h = round(float(h), 15)
        key = (h, theta)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        n, th = self.n, theta
        v = slice(n, 2 * n)
        if self._eig is not None:
            lam, vec, inv = self._eig
            p = phi_scalar(th * h * lam, 3)
            p2, p3 = th**2 * p[2], th**3 * p[3]
            mats = [p[0], th * p[1] - 3 * p2 + 4 * p3, 2 * p2 - 4 * p3, 4 * p3 - p2]
            out = [((vec * mats[0]) @ inv).real]
            out += [((vec * (h * m)) @ inv[:, v]).real for m in mats[1:]]
        else:
            p = phi_functions(self._lin, th * h, 3)
            out = [p[0], (h * (th * p[1] - 3 * th**2 * p[2] + 4 * th**3 * p[3]))[:, v],
                   (h * (2 * th**2 * p[2] - 4 * th**3 * p[3]))[:, v],
                   (h * (4 * th**3 * p[3] - th**2 * p[2]))[:, v]]  # fmt: skip
        out = tuple(np.ascontiguousarray(m) for m in out)
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[key] = out
        return out
