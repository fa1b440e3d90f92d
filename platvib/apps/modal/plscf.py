"""Poly-reference least-squares complex frequency-domain estimator (pLSCF, "PolyMAX").

After Guillaume, Verboven, Vanlanduit, Van der Auweraer and Peeters, "A poly-reference
implementation of the least-squares complex frequency-domain estimator" (IMAC 2003) and
Peeters, Van der Auweraer, Guillaume and Leuridan, "The PolyMAX frequency-domain method: a
new standard for modal parameter estimation?" (Shock and Vibration 11, 2004).

The FRFs in the band are modelled as a right matrix-fraction ``H(w) = N(z) D(z)^-1`` in
``z = exp(j w dt)``, ``dt = 1 / (2 f_hi)``, with real matrix coefficients, ``N_o(z) =
sum_r z^r beta_or`` (1 x n_in) for each output and ``D(z) = sum_r z^r alpha_r`` (n_in x
n_in), the highest ``alpha_p = I``. The linearised equation error ``N_o - H_o D``, weighted
per frequency by the inverse standard deviation of the FRF (from the coherence and the
number of averages), is minimised in least squares; the numerator coefficients are
eliminated (the reduced normal equations ``M = sum_o T_o - S_o^T R_o^-1 S_o``), so the
cost is small. The normal-equation blocks for the highest order hold those of every lower
order as leading blocks, so all orders of the stabilisation diagram share one pass over the
data. The poles are the eigenvalues of the block companion matrix of ``D``, mapped back by
``lambda = ln(z) / dt``; a pole's shape (for clustering) is ``N(z) v`` with ``v`` the
participation vector.
"""

from __future__ import annotations

import numpy as np

__all__ = ["frf_weights", "normal_blocks", "plscf_order", "plscf_orders"]


def frf_weights(H: np.ndarray, coherence: np.ndarray, n_averages: int) -> np.ndarray:
    """Inverse standard deviation of each output's FRF (n_f, n_out) (H1 variance formula).

    ``var(H) = (1 - g2) / (2 n g2) |H|^2`` per output (averaged over the inputs).

    Args:
        H: FRFs (n_f, n_out, n_in).
        coherence: Multiple coherence (n_f, n_out).
        n_averages: Welch windows averaged.
    """
    g2 = np.clip(coherence, 1e-3, 1 - 1e-6)
    mag2 = np.mean(np.abs(H) ** 2, axis=2)
    var = (1 - g2) / (2 * max(n_averages, 1) * g2) * mag2
    return 1.0 / np.sqrt(np.maximum(var, 1e-300))


def normal_blocks(w_rad: np.ndarray, H: np.ndarray, weight: np.ndarray, dt: float, p: int):
    """The blocks R_o, S_o, T_o of the normal equations for the highest order ``p``.

    Args:
        w_rad: Frequencies [rad/s] (n_f,).
        H: FRFs (n_f, n_out, n_in).
        weight: Weight per frequency and output (n_f, n_out).
        dt: The z-domain step [s].
        p: The highest model order.
    """
    nf, no, ni = H.shape
    # every block is Toeplitz in the orders: entry (r, s) is sum_f g(f) z_f^(s - r), so only
    # the 2p + 1 lags are summed over the frequencies (not (p + 1)^2 products)
    lags = np.arange(-p, p + 1)
    Zd = np.exp(1j * np.outer(w_rad * dt, lags))  # (nf, 2p+1)
    r_idx = np.arange(p + 1)
    lag_index = (r_idx[None, :] - r_idx[:, None]) + p  # s - r, shifted
    R = np.empty((no, p + 1, p + 1))
    S = np.empty((no, p + 1, (p + 1) * ni))
    T = np.empty((no, (p + 1) * ni, (p + 1) * ni))
    for o in range(no):
        q = weight[:, o] ** 2
        h = H[:, o, :]  # (nf, ni)
        c = (q @ Zd).real  # (2p+1,)
        sc = -((q[:, None] * h).T @ Zd).real  # (ni, 2p+1)
        tc = (
            (q[:, None, None] * h.conj()[:, :, None] * h[:, None, :]).reshape(nf, ni * ni).T @ Zd
        ).real.reshape(ni, ni, 2 * p + 1)
        R[o] = c[lag_index]
        S[o] = sc[:, lag_index].transpose(1, 2, 0).reshape(p + 1, (p + 1) * ni)
        T[o] = tc[:, :, lag_index].transpose(2, 0, 3, 1).reshape((p + 1) * ni, (p + 1) * ni)
    return R, S, T


def plscf_order(blocks, p: int, ni: int, dt: float):
    """Poles [rad/s] and shapes (n_poles, n_out) of the model of order ``p``.

    Args:
        blocks: :func:`normal_blocks` for an order at least ``p``.
        p: The model order.
        ni: Number of inputs.
        dt: The z-domain step [s].
    """
    R, S, T = blocks
    k = p + 1
    Rp, Sp, Tp = R[:, :k, :k], S[:, :k, : k * ni], T[:, : k * ni, : k * ni]
    RiS = np.linalg.solve(Rp, Sp)  # (no, k, k ni)
    Mm = np.sum(Tp - np.swapaxes(Sp, 1, 2) @ RiS, axis=0)
    n = p * ni
    scale = np.sqrt(np.abs(np.diag(Mm)))  # equilibrate before solving (powers of z differ)
    scale[scale == 0] = 1.0
    Ms = Mm[:n, :n] / np.outer(scale[:n], scale[:n])
    rhs = Mm[:n, n:] / scale[:n, None]
    a_low = -np.linalg.lstsq(Ms, rhs, rcond=None)[0] / scale[:n, None]
    alpha = np.vstack([a_low, np.eye(ni)])  # (k ni, ni): alpha_0 .. alpha_p stacked
    comp = np.zeros((n, n))
    if p > 1:
        comp[: n - ni, ni:] = np.eye(n - ni)
    comp[n - ni :, :] = -np.hstack(list(a_low.reshape(p, ni, ni)))
    if ni == 1:  # the companion's eigenvector is [1, z, z^2, ...]: no vectors needed
        mu = np.linalg.eigvals(comp).astype(complex)
        v = np.ones((1, n), complex)
    else:
        mu, V = np.linalg.eig(comp)
        v = V[:ni]  # participation vectors (ni, n)
    lam = np.log(mu.astype(complex)) / dt
    beta = -(RiS @ alpha)  # (no, k, ni)
    zp = mu[None, :] ** np.arange(k)[:, None]  # (k, n)
    shapes = np.einsum("rn,ori,in->no", zp, beta, v)
    return lam, shapes


def plscf_orders(w_rad, H, weight, dt, orders):
    """``(order, poles, shapes)`` for every order in ``orders`` (one pass over the data).

    Args:
        w_rad: Frequencies [rad/s] (n_f,).
        H: FRFs (n_f, n_out, n_in).
        weight: Weight per frequency and output (n_f, n_out).
        dt: The z-domain step [s].
        orders: Model orders.
    """
    blocks = normal_blocks(w_rad, H, weight, dt, max(orders))
    ni = H.shape[2]
    return [(p, *plscf_order(blocks, p, ni, dt)) for p in orders]
