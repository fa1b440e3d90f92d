"""Frequency response functions from measured records: H1, H2, Hv with coherence (Welch).

The spectra are scipy's (:func:`scipy.signal.csd`, Welch averaging, any window, any overlap);
this module only combines them. With ``n_in`` inputs (forces) and ``n_out`` outputs, at each
frequency ``Gxx`` is the ``n_in x n_in`` input cross-spectral matrix, ``Gyx`` the
``n_out x n_in`` output-input one, and

- ``H1 = Gyx Gxx^-1`` (unbiased by output noise; the multiple-input estimator),
- ``H2`` (one input only): ``Gyy / Gxy`` per output (unbiased by input noise),
- ``Hv`` (one input only): the total-least-squares estimator, from the smallest eigenvector
  of ``[[Gxx, Gxy], [Gyx, Gyy]]`` per output (noise on both),
- the multiple coherence of each output ``Gyx Gxx^-1 Gxy / Gyy`` (the ordinary coherence
  for one input).

The per-window FFTs are kept (``segments``) so that the modal fits can estimate their
uncertainty by the jackknife over groups of windows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from platvib.errors import ArgumentError, DataError

__all__ = ["FRF", "estimate_frf", "window_spectra"]


@dataclass(frozen=True, eq=False)
class FRF:
    """FRFs of ``n_out`` outputs to ``n_in`` inputs on a frequency grid.

    Attributes:
        frequency_hz: The grid [Hz] (n_f,).
        H: The FRFs (n_f, n_out, n_in) [output unit / input unit].
        coherence: Multiple coherence of each output (n_f, n_out) [-].
        estimator: ``H1``, ``H2`` or ``Hv``.
        n_averages: The number of Welch windows averaged.
        Gxx: Input cross-spectra (n_f, n_in, n_in) (one-sided, Welch).
        Gyx: Output-input cross-spectra (n_f, n_out, n_in).
        Gyy: Output auto-spectra (n_f, n_out).
    """

    frequency_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    estimator: str
    n_averages: int
    Gxx: np.ndarray
    Gyx: np.ndarray
    Gyy: np.ndarray


def window_spectra(
    x: np.ndarray, fs: float, nperseg: int, window: str = "hann", overlap: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """The FFT of every Welch window of every channel (the spectra before averaging).

    Args:
        x: Channels (n_ch, n) [any unit].
        fs: Sample rate [Hz].
        nperseg: Window length [samples].
        window: A scipy window name.
        overlap: Fraction of overlap in [0, 1).

    Returns:
        ``f`` [Hz] (n_f,) and the scaled FFTs (n_win, n_ch, n_f) such that the Welch
        cross-spectrum of channels i, j is ``2 mean(conj(X_j) X_i)`` (one-sided density).
    """
    noverlap = int(round(overlap * nperseg))
    f, _, Z = signal.stft(
        x,
        fs=fs,
        window=window,
        nperseg=nperseg,
        noverlap=noverlap,
        boundary=None,
        padded=False,
        detrend="constant",
        scaling="psd",
        axis=-1,
    )
    return f, np.moveaxis(Z, -1, 0)  # (n_win, n_ch, n_f)


def _spectra_from_windows(X: np.ndarray, Y: np.ndarray):
    """Averaged Gxx (n_f, ni, ni), Gyx (n_f, no, ni), Gyy (n_f, no) from window FFTs."""
    Gxx = np.einsum("wif,wjf->fij", X, X.conj()) / X.shape[0]
    Gyx = np.einsum("wif,wjf->fij", Y, X.conj()) / X.shape[0]
    Gyy = np.einsum("wif,wif->fi", Y, Y.conj()).real / X.shape[0]
    return Gxx, Gyx, Gyy


def frf_from_spectra(Gxx, Gyx, Gyy, estimator: str = "H1"):
    """FRFs and multiple coherence from averaged spectra (see the module docstring)."""
    ni = Gxx.shape[1]
    H1 = np.linalg.solve(Gxx, np.swapaxes(Gyx, 1, 2).conj()).conj()  # Gyx Gxx^-1 (Gxx hermitian)
    H1 = np.swapaxes(H1, 1, 2)
    coh = np.einsum("foi,foi->fo", H1, Gyx.conj()).real / np.maximum(Gyy, 1e-300)
    coh = np.clip(coh, 0.0, 1.0)
    if estimator == "H1":
        return H1, coh
    if ni != 1:
        raise ArgumentError(f"the {estimator} estimator needs one input (given {ni}); use H1")
    gxx = Gxx[:, 0, 0].real
    gyx = Gyx[:, :, 0]
    if estimator == "H2":
        return (Gyy / np.where(gyx == 0, 1e-300, gyx.conj()))[:, :, None], coh
    if estimator == "Hv":
        # TLS: H = (Gyy - Gxx + sqrt((Gxx - Gyy)^2 + 4|Gyx|^2)) / (2 Gxy)
        d = Gyy - gxx[:, None]
        s = np.sqrt(d**2 + 4 * np.abs(gyx) ** 2)
        return ((d + s) / (2 * np.where(gyx == 0, 1e-300, gyx.conj())))[:, :, None], coh
    raise ArgumentError(f"unknown FRF estimator {estimator!r} (H1, H2 or Hv)")


def estimate_frf(
    inputs: np.ndarray,
    outputs: np.ndarray,
    fs: float,
    *,
    nperseg: int | None = None,
    window: str = "hann",
    overlap: float = 0.5,
    estimator: str = "H1",
) -> FRF:
    """FRFs of measured records by Welch averaging.

    Args:
        inputs: Forces (n_in, n) [N].
        outputs: Responses (n_out, n) [any unit].
        fs: Sample rate [Hz].
        nperseg: Window length [samples] (default: an eighth of the record, at least 256).
        window: A scipy window name (``hann`` for random excitation).
        overlap: Window overlap fraction.
        estimator: ``H1`` (any number of inputs), ``H2`` or ``Hv`` (one input).

    Raises:
        DataError: the record is shorter than two windows, or the inputs are linearly
            dependent (their cross-spectral matrix is singular).
    """
    x = np.atleast_2d(np.asarray(inputs, float))
    y = np.atleast_2d(np.asarray(outputs, float))
    n = x.shape[1]
    nperseg = int(nperseg or max(256, n // 8))
    if n < 2 * nperseg:
        raise DataError(f"record of {n} samples is shorter than two windows of {nperseg}")
    if not 0 <= overlap < 1:
        raise ArgumentError(f"overlap {overlap} is not in [0, 1)")
    f, X = window_spectra(x, fs, nperseg, window, overlap)
    _, Y = window_spectra(y, fs, nperseg, window, overlap)
    Gxx, Gyx, Gyy = _spectra_from_windows(X, Y)
    if x.shape[0] > 1:
        cond = np.linalg.cond(Gxx[1:])
        if np.median(cond) > 1e8:
            raise DataError("the inputs are linearly dependent (one force drives them all)")
    H, coh = frf_from_spectra(Gxx, Gyx, Gyy, estimator)
    return FRF(f, H, coh, estimator, X.shape[0], Gxx, Gyx, Gyy)
