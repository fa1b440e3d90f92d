"""Least-squares frequency-domain (LSFD) residues, shapes and residual terms for known poles.

For the poles ``lambda_k`` found by pLSCF the FRFs are fitted, in weighted linear least
squares, by the pole-residue model

``H(w) = sum_k R_k / (j w - lambda_k) + conj(R_k) / (j w - conj(lambda_k)) + UR + LR / (j w)^2``

with complex residue matrices ``R_k`` (n_out x n_in) and real upper and lower residual terms
``UR``, ``LR`` (the modes above and below the band). A mode's shape is the first left
singular vector of ``R_k`` (rank one for a physical mode: ``psi L^T``), scaled so that its
largest entry is real and 1.
"""

from __future__ import annotations

import numpy as np

__all__ = ["lsfd", "normalise_shape", "synthesise"]


def _basis(w_rad: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Complex basis (n_f, 2 m + 2) for real unknowns [Re R, Im R per pole, UR, LR]."""
    s = 1j * w_rad[:, None]
    p = poles[None, :]
    a = 1 / (s - p) + 1 / (s - p.conj())
    b = 1j / (s - p) - 1j / (s - p.conj())
    cols = np.empty((w_rad.size, 2 * poles.size + 2), complex)
    cols[:, 0 : 2 * poles.size : 2] = a
    cols[:, 1 : 2 * poles.size : 2] = b
    cols[:, -2] = 1.0
    cols[:, -1] = 1 / s[:, 0] ** 2
    return cols


def lsfd(w_rad: np.ndarray, H: np.ndarray, weight: np.ndarray, poles: np.ndarray):
    """Residues (m, n_out, n_in) and residual terms (2, n_out, n_in) by weighted LSFD.

    Args:
        w_rad: Frequencies [rad/s] (n_f,).
        H: FRFs (n_f, n_out, n_in).
        weight: Per-frequency weight of each output (n_f, n_out).
        poles: The poles [rad/s] (m,), upper half plane.
    """
    nf, no, ni = H.shape
    m = poles.size
    G = _basis(w_rad, poles)
    res = np.zeros((m, no, ni), complex)
    resid = np.zeros((2, no, ni))
    for o in range(no):
        A = weight[:, o, None] * G
        A = np.vstack([A.real, A.imag])
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0] = 1.0
        rhs = weight[:, o, None] * H[:, o, :]
        rhs = np.vstack([rhs.real, rhs.imag])
        x = np.linalg.lstsq(A / scale, rhs, rcond=None)[0] / scale[:, None]
        res[:, o, :] = x[0 : 2 * m : 2] + 1j * x[1 : 2 * m : 2]
        resid[:, o, :] = x[-2:]
    return res, resid


def synthesise(w_rad: np.ndarray, poles: np.ndarray, res: np.ndarray, resid: np.ndarray):
    """The FRFs (n_f, n_out, n_in) of the pole-residue model.

    Args:
        w_rad: Frequencies [rad/s] (n_f,).
        poles: Poles [rad/s] (m,).
        res: Residues (m, n_out, n_in).
        resid: Upper and lower residual terms (2, n_out, n_in).
    """
    s = 1j * w_rad[:, None, None, None]
    p = poles[None, :, None, None]
    H = np.sum(res[None] / (s - p) + res.conj()[None] / (s - p.conj()), axis=1)
    return H + resid[0][None] + resid[1][None] / (1j * w_rad[:, None, None]) ** 2


def normalise_shape(shape: np.ndarray) -> np.ndarray:
    """The shape scaled so that its largest-magnitude entry is 1 (real).

    Args:
        shape: A complex shape.
    """
    shape = np.asarray(shape, complex)
    k = int(np.argmax(np.abs(shape)))
    return shape / shape[k] if shape[k] != 0 else shape


def residue_shape(residue: np.ndarray) -> np.ndarray:
    """A mode's shape from its residue matrix (n_out, n_in): first left singular vector."""
    u, _, _ = np.linalg.svd(residue)
    return normalise_shape(u[:, 0])
