"""The exponential integrator: phi functions and polynomial quadrature weights.

The linear part ``z' = A z + B u`` is integrated exactly by the matrix exponential; the
input, interpolated by a polynomial over each step, and the nonlinear remainder (an
exponential Adams-Bashforth history) enter through the weights of :func:`weights`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "INPUT_NODES",
    "MAX_RUN_BYTES",
    "MAX_SINESTREAM_STEPS",
    "bytes_per_step",
    "phi_functions",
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
