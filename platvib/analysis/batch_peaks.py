"""The batch engine's peak tool response: the true maximum of ``|ee_z / input|`` per row.

For N configurations at once, from the engine's Cholesky-reduced matrices and the
eigen-decomposition of the first-order matrices it already has:

- rows of simple eigenvalues: exact complex modal superposition
  ``(K + sC + s^2 M)^-1 = L^-T sum_r v_r v_r^T / (a_r (s - lambda_r)) L^-1`` with
  ``a_r = v_r^T (2 lambda_r I + Ct) v_r`` (exact for a symmetric quadratic eigenproblem with
  simple eigenvalues), summed pair by pair in real arithmetic when the row's 2n eigenvalues
  are n complex pairs;
- rows with two eigenvalues within the engine's threshold of each other (equal frequencies,
  a critically damped mode) by a direct solve ``(K + sC + s^2 M) q = (b_k + s b_c + s^2 b_m) x``
  at every frequency the search visits, as :func:`platvib.analysis.frf.frf` does.

The maximum over the band is found by :func:`platvib.analysis.peaks.band_maxima` (Newton
ascent on ``|H|^2`` from each damped pole's frequency and the band edges), not on a grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from platvib.analysis.peaks import band_maxima, direct_evaluator, modal_evaluator
from platvib.analysis.statespace import near_real

__all__ = ["PeakInputs", "peak_ee_z"]

#: Rows evaluated together in the modal ascent (working arrays stay in cache).
ROW_BLOCK = 2048


@dataclass(frozen=True, eq=False)
class PeakInputs:
    """Free-DOF quantities of N rows the peak needs (all arrays have N rows first).

    Attributes:
        m: Mass matrices ``(N, n, n)``.
        k: Stiffness matrices ``(N, n, n)``.
        c: Damping diagonals ``(N, n)`` (C is diagonal).
        ct: Reduced damping ``L^-1 C L^-T``, ``(N, n, n)``.
        linv: ``L^-1`` with ``M = L L^T``, ``(N, n, n)``.
        lam: First-order eigenvalues ``(N, 2n)``.
        vec: Their eigenvectors (reduced coordinates) ``(N, 2n, 2n)``.
        poles: The n damped eigenvalues of each row (``Im >= 0``), ``(N, n)``.
        b_m: Input vectors on x'', ``(N, n)``.
        b_c: Input vectors on x', ``(N, n)``.
        b_k: Input vectors on x, ``(N, n)``.
        erow: Tool row of ee_z over the free DOFs, ``(N, n)``.
        direct: The tool's direct term on ee_z, ``(N,)``.
    """

    m: np.ndarray
    k: np.ndarray
    c: np.ndarray
    ct: np.ndarray
    linv: np.ndarray
    lam: np.ndarray
    vec: np.ndarray
    poles: np.ndarray
    b_m: np.ndarray
    b_c: np.ndarray
    b_k: np.ndarray
    erow: np.ndarray
    direct: np.ndarray


def peak_ee_z(
    p: PeakInputs, close: np.ndarray, skip: np.ndarray, omega_band: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """True maximum of ``|ee_z / input|`` over the band, its frequency and an edge flag.

    Args:
        p: The rows' matrices and eigen-decompositions.
        close: Rows with (nearly) repeated eigenvalues, solved directly, ``(N,)``.
        skip: Rows not computed (statically unstable: NaN), ``(N,)``.
        omega_band: ``(omega_min, omega_max)`` [rad/s].

    Returns:
        ``(peak [m/m], frequency [rad/s], at_band_edge)``, each ``(N,)`` (NaN / False on
        skipped rows).
    """
    n_cfg, n = p.erow.shape
    peak2 = np.full(n_cfg, np.nan)
    at_w = np.full(n_cfg, np.nan)
    edge = np.zeros(n_cfg, dtype=bool)
    lo, hi = omega_band
    close = close & ~skip
    h_inf, residues = _modal_residues(p, close)
    paired = (np.count_nonzero(~near_real(p.lam) & (p.lam.imag > 0), axis=1) == n) & ~close & ~skip
    for rows, is_paired in ((np.flatnonzero(paired), True), (np.flatnonzero(~paired), False)):
        rows = rows[~close[rows] & ~skip[rows]]
        for start in range(0, rows.size, ROW_BLOCK):
            sub = rows[start : start + ROW_BLOCK]
            lam_s, res_s = p.lam[sub], residues[sub]
            if is_paired:  # the upper member of each pair carries the pair
                upper = np.argsort(-lam_s.imag, axis=1)[:, :n]
                lam_s = np.take_along_axis(lam_s, upper, axis=1)
                res_s = np.take_along_axis(res_s, upper, axis=1)
            evaluate = modal_evaluator(h_inf[sub], lam_s, res_s)
            peak2[sub], at_w[sub], edge[sub] = band_maxima(evaluate, p.poles[sub], lo, hi)
    rows = np.flatnonzero(close)
    chunk = 64
    for start in range(0, rows.size, chunk):
        sub = rows[start : start + chunk]
        idx = np.arange(n)
        c_full = np.zeros((sub.size, n, n))
        c_full[:, idx, idx] = p.c[sub]
        evaluate = direct_evaluator(
            p.m[sub], c_full, p.k[sub], p.b_m[sub], p.b_c[sub], p.b_k[sub], p.erow[sub],
            p.direct[sub],
        )  # fmt: skip
        peak2[sub], at_w[sub], edge[sub] = band_maxima(
            evaluate, p.poles[sub], lo, hi, iterations=16, keep=99
        )
    return np.sqrt(peak2), at_w, edge


def _modal_residues(p: PeakInputs, close: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``H(s) = h_inf + sum_r c_r / (s - lambda_r)`` of ee_z per row: ``h_inf`` and ``c_r``.

    The base-acceleration term is removed exactly: ``q = d0 x + D^-1 (f0 + s f1) x`` with
    ``d0 = M^-1 b_m``, ``f0 = b_k - K d0``, ``f1 = b_c - C d0``; the modal sum of
    ``D^-1 (f0 + s f1)`` gives ``(beta0 + beta1 s)/(s - lambda)``, i.e.
    ``c = beta0 + beta1 lambda`` and a constant ``sum beta1``.
    """
    n = p.erow.shape[1]
    d0 = np.linalg.solve(p.m, p.b_m[..., None])[..., 0]
    f0 = p.b_k - (p.k @ d0[..., None])[..., 0]
    f1 = p.b_c - p.c * d0
    h_static = (p.erow * d0).sum(axis=1) + p.direct
    # rows: tool row, f0, f1 in the Cholesky-reduced coordinates, projected on the modes
    g = np.stack((p.erow, f0, f1), axis=1) @ p.linv.transpose(0, 2, 1)  # (N, 3, n)
    v = p.vec[:, :n, :]  # displacement parts of the eigenvectors, (N, n, 2n)
    proj = g.astype(complex) @ v  # (N, 3, 2n)
    a_r = 2.0 * p.lam * (v * v).sum(axis=1) + (v * (p.ct @ v)).sum(axis=1)
    a_r[close] = 1.0  # (near) zero for a defective pair; those rows are solved directly
    alpha = proj[:, 0] / a_r
    beta0 = alpha * proj[:, 1]
    beta1 = alpha * proj[:, 2]
    h_inf = h_static + beta1.sum(axis=1).real
    return h_inf, beta0 + beta1 * p.lam
