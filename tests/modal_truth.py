"""Continuous-time truth for the modal-analysis tests: records of a known M, C, K chain.

The system is built from chosen modes (so the tests know them exactly): ``M`` diagonal
masses, ``K`` and ``C`` from mass-normalised real shapes ``Phi`` (``Phi^T M Phi = I``):
``K = M Phi diag(w^2) Phi^T M``, ``C = M Phi diag(2 zeta w) Phi^T M``. Its true poles are
those of the state matrix (checked, not assumed). The response is computed EXACTLY for a
force that is linear between the points of a fine grid (``oversample`` times the sampling
rate): each complex mode of the state space is a first-order recursion discretised with the
first-order hold (the matrix-exponential solution, written per mode and run by
``scipy.signal.lfilter``). The force is a smooth band-limited random signal on that fine
grid; the records keep every ``oversample``-th point, then get white measurement noise at
``snr_db``. None of this is the estimator's model (a discrete-time polynomial or a
stochastic state space at the sampling step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

#: The default truth: 5 modes in 6-70 Hz, a pair 2 % apart (22 / 22.44 Hz), damping 1-3 %.
FREQS_HZ = (9.0, 22.0, 22.44, 37.0, 55.0)
ZETAS = (0.03, 0.015, 0.012, 0.01, 0.02)


@dataclass
class Truth:
    """A chain's true modes and its matrices."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    frequency_hz: np.ndarray  # undamped |lambda| / 2 pi, ascending
    damping_ratio: np.ndarray
    shapes: np.ndarray  # (n_dof, n_modes), real (proportional damping)


def make_truth(freqs_hz=FREQS_HZ, zetas=ZETAS, seed: int = 21) -> Truth:
    """Build the M, C, K system whose modes are the given ones (shapes random, orthogonal)."""
    n = len(freqs_hz)
    rng = np.random.default_rng(seed)
    m = rng.uniform(0.5, 2.0, n)
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    phi = q / np.sqrt(m)[:, None]  # Phi^T M Phi = I
    w = 2 * np.pi * np.asarray(freqs_hz, float)
    Mm = np.diag(m)
    K = Mm @ phi @ np.diag(w**2) @ phi.T @ Mm
    C = Mm @ phi @ np.diag(2 * np.asarray(zetas) * w) @ phi.T @ Mm
    K, C = (K + K.T) / 2, (C + C.T) / 2
    lam = np.linalg.eigvals(_state_matrix(Mm, C, K))
    lam = lam[lam.imag > 0]
    order = np.argsort(np.abs(lam))
    lam = lam[order]
    f = np.abs(lam) / (2 * np.pi)
    z = -lam.real / np.abs(lam)
    idx = np.argsort(w)
    assert np.allclose(f, np.asarray(freqs_hz)[idx], rtol=1e-9)
    assert np.allclose(z, np.asarray(zetas)[idx], rtol=1e-7)
    return Truth(Mm, C, K, f, z, phi[:, idx])


def _state_matrix(M, C, K):
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])


def _force(n_fine: int, n_in: int, fs_fine: float, f_hi: float, rng) -> np.ndarray:
    """Smooth random force: white noise low-passed well below the coarse Nyquist."""
    white = rng.standard_normal((n_in, n_fine + 400))
    sos = signal.butter(8, f_hi, fs=fs_fine, output="sos")
    return signal.sosfilt(sos, white, axis=1)[:, 400:]


def simulate(
    truth: Truth,
    *,
    fs: float = 200.0,
    duration: float = 300.0,
    inputs=(3,),
    outputs=(0, 1, 2, 3, 4),
    oversample: int = 16,
    f_hi: float = 85.0,
    snr_db: float | None = 26.0,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact accelerations of the chain under random forces at the DOFs ``inputs``.

    Returns:
        ``t`` [s] (n,), forces (n_in, n) [N], accelerations (n_out, n) [m/s^2], noisy at
        ``snr_db`` per channel (forces too) unless ``snr_db`` is None.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * fs))
    h = 1.0 / (fs * oversample)
    n_fine = (n - 1) * oversample + 1
    u = _force(n_fine, len(inputs), 1.0 / h, f_hi, rng)
    acc_all = respond(truth, u, h, inputs, keep=oversample)
    y = acc_all[list(outputs)]
    f = u[:, ::oversample].copy()
    t = np.arange(n) / fs
    if snr_db is not None:
        for arr in (f, y):
            rms = np.sqrt(np.mean(arr**2, axis=1, keepdims=True))
            arr += rms * 10 ** (-snr_db / 20) * rng.standard_normal(arr.shape)
    return t, f, y


def speed_record(truth: Truth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The issue's speed record: 120 s of 6 channels at 1 kHz (one channel twice over, as
    a second sensor on DOF 1), one force, exactly simulated at 8x the sampling rate."""
    return simulate(
        truth, fs=1000.0, duration=120, seed=99, outputs=(0, 1, 2, 3, 4, 1), oversample=8,
        f_hi=300,
    )  # fmt: skip


def respond(truth: Truth, u: np.ndarray, h: float, inputs, keep: int = 1) -> np.ndarray:
    """Exact accelerations of all DOFs for forces ``u`` (n_in, n_fine) linear between points
    ``h`` apart (first-order hold per complex mode), at every ``keep``-th point."""
    n_dof = truth.M.shape[0]
    A = _state_matrix(truth.M, truth.C, truth.K)
    Mi = np.linalg.inv(truth.M)
    B = np.zeros((2 * n_dof, len(inputs)))
    for j, dof in enumerate(inputs):
        B[n_dof:, j] = Mi[:, dof]
    lam, V = np.linalg.eig(A)
    Bm = np.linalg.solve(V, B)  # modal input matrix
    e = np.exp(lam * h)
    g0 = (e - 1) / lam  # integral of exp(lam s) over [0, h]
    g1 = (e - 1 - lam * h) / (lam**2 * h)  # weight of the slope
    xm = np.zeros((2 * n_dof, u[:, ::keep].shape[1]), complex)
    for i in range(2 * n_dof):
        drive = Bm[i] @ u  # x[k+1] = e x[k] + (g0 - g1) u[k] + g1 u[k+1], x[0] = 0
        zi = np.array([-g1[i] * drive[0]])
        xi, _ = signal.lfilter([g1[i], g0[i] - g1[i]], [1.0, -e[i]], drive, zi=zi)
        xm[i] = xi[::keep]
    x = (V @ xm).real
    return (A @ x)[n_dof:] + B[n_dof:] @ u[:, ::keep]


def simulate_hammer(
    truth: Truth,
    *,
    fs: float = 500.0,
    n_hits: int = 12,
    spacing_s: float = 6.0,
    width_s: float = 0.015,
    input_dof: int = 3,
    outputs=(0, 1, 2, 3, 4),
    oversample: int = 16,
    snr_db: float = 26.0,
    double_hit: int | None = None,
    overload: int | None = None,
    seed: int = 0,
):
    """Exact accelerations under hammer hits (Hann pulses of ``width_s``, random heights).

    Hit ``double_hit`` bounces (a second, smaller pulse 40 ms later); hit ``overload`` is
    clipped by the force channel (its top half cut off in the record, not in the physics).
    """
    rng = np.random.default_rng(seed)
    h = 1.0 / (fs * oversample)
    n = int(round(n_hits * spacing_s * fs))
    n_fine = (n - 1) * oversample + 1
    u = np.zeros((1, n_fine))
    m = int(round(width_s / h))
    pulse = 0.5 * (1 - np.cos(2 * np.pi * np.arange(m + 1) / m))
    starts = []
    for k in range(n_hits):
        s = int(round((0.5 + k * spacing_s + rng.uniform(0, 0.3)) / h))
        amp = rng.uniform(80, 120)
        u[0, s : s + m + 1] += amp * pulse
        if k == double_hit:
            s2 = s + int(round(0.04 / h))
            u[0, s2 : s2 + m + 1] += 0.5 * amp * pulse
        starts.append(s)
    acc = respond(truth, u, h, (input_dof,), keep=oversample)[list(outputs)]
    f = u[:, ::oversample].copy()
    for arr in (f, acc):
        rms = np.sqrt(np.mean(arr**2, axis=1, keepdims=True))
        arr += rms * 10 ** (-snr_db / 20) * rng.standard_normal(arr.shape)
    if overload is not None:  # the ADC clips the noisy force at its range
        s = starts[overload] // oversample
        seg = slice(s, s + m // oversample + 2)
        f[0, seg] = np.minimum(f[0, seg], 0.5 * f[0, seg].max())
    return np.arange(n) / fs, f, acc
