"""Covariance-driven stochastic subspace identification (SSI-cov), output only.

After Peeters and De Roeck, "Reference-based stochastic subspace identification for
output-only modal analysis" (MSSP 13, 1999) and Van Overschee and De Moor, "Subspace
identification for linear systems" (1996). The outputs' covariances ``R_i = E[y_(k+i)
y_k^T]`` (i = 1 .. 2s - 1) fill the block Toeplitz matrix ``T = O C_ref`` (block (a, b) is
``R_(s + a - b)``), whose SVD gives the observability matrix ``O = U_n S_n^(1/2)`` of every
order n at once; ``A = O_up^+ O_down`` (shift invariance), ``C`` is the first block row;
the poles are ``lambda = fs ln(eig A)`` and the shapes ``C psi``. The covariances are
accumulated per time block, so that a jackknife over the blocks gives the uncertainty.

SSI-data (the data-driven variant, same references): the block Hankel matrix of the
outputs ``H = [Y_past; Y_future]`` (2s block rows) is reduced by its LQ factorisation
``H = L Q^T``; the projection of the future on the past is ``L21 Q1^T``, so the SVD of
``L21`` gives the observability matrix. ``L`` is the Cholesky factor of ``H H^T`` (the
same triangle as the LQ's), which is accumulated per time block for the jackknife without
forming ``Q``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

__all__ = ["block_covariances", "decimate", "hankel_grams", "ssi_cov_orders", "ssi_data_orders"]


def decimate(y: np.ndarray, fs: float, f_hi: float) -> tuple[np.ndarray, float]:
    """Low-pass and down-sample (zero phase) so that the band's top is at most 0.4 fs.

    Args:
        y: Channels (n_ch, n).
        fs: Sample rate [Hz].
        f_hi: Top of the band [Hz].
    """
    q = int(fs // (2.5 * f_hi))
    while q > 1:
        step = min(q, 8)
        y = signal.decimate(y, step, ftype="fir", axis=-1, zero_phase=True)
        fs /= step
        q = int(fs // (2.5 * f_hi))
    return y, fs


def block_covariances(y: np.ndarray, n_lags: int, n_blocks: int) -> tuple[np.ndarray, np.ndarray]:
    """Sums of lagged products per time block and the counts.

    Args:
        y: Channels (n_out, n), zero mean.
        n_lags: Lags 0 .. n_lags - 1.
        n_blocks: Contiguous time blocks.

    Returns:
        ``S`` (n_blocks, n_lags, n_out, n_out) with ``S[b, i] = sum_k y_(k+i) y_k^T`` over
        block b, and the number of products per block and lag (n_blocks, n_lags).
    """
    no, n = y.shape
    edges = np.linspace(0, n, n_blocks + 1).astype(int)
    S = np.zeros((n_blocks, n_lags, no, no))
    cnt = np.zeros((n_blocks, n_lags))
    for b in range(n_blocks):
        seg = y[:, edges[b] : edges[b + 1]]
        m = seg.shape[1]
        for i in range(n_lags):
            S[b, i] = seg[:, i:] @ seg[:, : m - i].T
            cnt[b, i] = m - i
    return S, cnt


def _toeplitz(R: np.ndarray, s: int) -> np.ndarray:
    no = R.shape[1]
    T = np.empty((s * no, s * no))
    for a in range(s):
        for b in range(s):
            T[a * no : (a + 1) * no, b * no : (b + 1) * no] = R[s + a - b]
    return T


def _lag0_toeplitz(R: np.ndarray, s: int) -> np.ndarray:
    """``E[Y Y^T]`` of ``s`` stacked outputs: block (a, b) is ``R_(a - b)`` (``R_-m = R_m^T``)."""
    no = R.shape[1]
    T = np.empty((s * no, s * no))
    for a in range(s):
        for b in range(s):
            T[a * no : (a + 1) * no, b * no : (b + 1) * no] = R[a - b] if a >= b else R[b - a].T
    return T


def ssi_cov_orders(R: np.ndarray, fs: float, orders, s: int, weighting: str = "upc"):
    """``(order, poles [rad/s], shapes)`` for every order from the covariances ``R``.

    Args:
        R: Covariances (2 s, n_out, n_out), lag 0 .. 2s - 1.
        fs: Sample rate of the data [Hz].
        orders: Model orders (even, at most ``s * n_out``).
        s: Block rows.
        weighting: ``upc`` (the Toeplitz matrix as it is) or ``cva`` (canonical variate
            analysis: whitened by the past's and the future's own covariance ``W`` (the same
            matrix for both), ``W^-1/2 T W^-1/2``, then ``O = W^1/2 U_n S_n^(1/2)``).
    """
    no = R.shape[1]
    T = _toeplitz(R, s)
    if weighting == "cva":
        # W^(-1/2) by eigenvalues, those under 1e-10 of the largest dropped (a channel
        # recorded twice makes W singular)
        ev, V = np.linalg.eigh(_lag0_toeplitz(R, s))
        keep = ev > 1e-10 * ev[-1]
        root = V[:, keep] * np.sqrt(ev[keep])
        inv_root = V[:, keep] / np.sqrt(ev[keep])
        U, sv, _ = np.linalg.svd(inv_root.T @ T @ inv_root)
        U = root @ U
    else:
        U, sv, _ = np.linalg.svd(T)
    out = []
    for n in orders:
        O = U[:, :n] * np.sqrt(sv[:n])
        A = np.linalg.lstsq(O[:-no], O[no:], rcond=None)[0]
        mu, psi = np.linalg.eig(A)
        lam = np.log(mu.astype(complex)) * fs
        out.append((n, lam, (O[:no] @ psi).T))
    return out


def choose_lags(n_out: int, max_order: int, fs: float, f_lo: float) -> int:
    """Block rows: enough for the highest order and for half a period of the band's low
    edge, capped at 600 rows of the Toeplitz matrix (a band reaching near 0 Hz would ask for
    thousands).

    Half a period, not a whole one: the covariances at long lags are the noisiest, and on
    30 records of the tests' truth (600 s, 200 Hz, band from 5 Hz) 20 rows instead of 40
    cut the frequency scatter of the 22-55 Hz modes from 1.6-2.9 to 1.0-2.1 times the
    Cramer-Rao bound and raised the least MAC from 0.989 to 0.996; the 9 Hz mode stays
    near 1.4 times the bound from 14 to 80 rows (scripts/bench_modal.py).
    """
    least = math.ceil(max_order / n_out) + 2
    period = min(math.ceil(0.5 * fs / max(f_lo, 1e-9)), max(600 // n_out, least))
    return max(least, period, 8)


def hankel_grams(y: np.ndarray, s: int, n_blocks: int) -> tuple[np.ndarray, np.ndarray]:
    """``H_b H_b^T`` of the block Hankel matrix (2 s block rows) per time block, and columns.

    Args:
        y: Channels (n_out, n), zero mean.
        s: Block rows of the past (and of the future).
        n_blocks: Contiguous time blocks (columns of H).
    """
    from numpy.lib.stride_tricks import sliding_window_view

    no, n = y.shape
    j = n - 2 * s + 1
    win = sliding_window_view(y, 2 * s, axis=1)  # (no, j, 2s)
    edges = np.linspace(0, j, n_blocks + 1).astype(int)
    G = np.zeros((n_blocks, 2 * s * no, 2 * s * no))
    cols = np.diff(edges).astype(float)
    for b in range(n_blocks):
        Hb = win[:, edges[b] : edges[b + 1], :].transpose(2, 0, 1).reshape(2 * s * no, -1)
        G[b] = Hb @ Hb.T
    return G, cols


def ssi_data_orders(gram: np.ndarray, fs: float, orders, s: int, no: int):
    """``(order, poles [rad/s], shapes)`` per order from ``H H^T / j`` (SSI-data, UPC).

    Args:
        gram: ``H H^T / j`` (2 s no, 2 s no).
        fs: Sample rate [Hz].
        orders: Model orders.
        s: Block rows of the past.
        no: Outputs.
    """
    m = s * no
    jitter = 1e-12 * np.trace(gram) / gram.shape[0]
    L = np.linalg.cholesky(gram + jitter * np.eye(gram.shape[0]))
    U, sv, _ = np.linalg.svd(L[m:, :m])
    out = []
    for n in orders:
        O = U[:, :n] * np.sqrt(sv[:n])
        A = np.linalg.lstsq(O[:-no], O[no:], rcond=None)[0]
        mu, psi = np.linalg.eig(A)
        out.append((n, np.log(mu.astype(complex)) * fs, (O[:no] @ psi).T))
    return out
