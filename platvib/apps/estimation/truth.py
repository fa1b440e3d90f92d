"""Records sampled from continuous-time truth, for checking the estimators (no inverse crime).

Both generators use methods the estimators do not: the analytic response from rest of
``m y'' + b y' + k y = f`` to a multisine (a band-limited random force: sines of random
frequency, amplitude and phase inside a band), and classical Runge-Kutta at a step 20 times
finer than the sample interval for an analytic force (a chirp) or a force held over each
sample period (a DAC), optionally with a step in ``k``. Noise: Gaussian, a given fraction
of the RMS position. The estimators discretise with matrix exponentials of a held, linear
or reconstructed force; neither generator does. A test holds the two generators equal to
1e-7 of the RMS on the same multisine.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "RATE",
    "dac_force",
    "linear_chirp",
    "multisine_lines",
    "multisine_record",
    "periodic_record",
    "rk4_record",
]

#: Sample rate of the generated records [Hz].
RATE = 1000.0


def multisine_lines(rng, band, lines):
    """Random frequencies [rad/s] and complex amplitudes of a multisine.

    Args:
        rng: ``numpy.random.Generator``.
        band: Lowest and highest frequency [Hz].
        lines: Number of sines.
    """
    w = 2 * np.pi * rng.uniform(band[0], band[1], lines)
    c = rng.standard_normal(lines) / math.sqrt(lines)
    return w, c * np.exp(1j * rng.uniform(0, 2 * np.pi, lines))


def multisine_record(m, b, k, *, duration=6.0, band=(1.0, 400.0), lines=200, seed=0, noise=1e-3):
    """Analytic response from rest to ``sum A_j cos(w_j t + phi_j)``, sampled at :data:`RATE`.

    Args:
        m: Mass [kg].
        b: Damping [N s/m].
        k: Stiffness [N/m].
        duration: [s].
        band: Band of the sines [Hz].
        lines: Number of sines.
        seed: Random seed (lines and noise).
        noise: Position noise std relative to the RMS position.

    Returns:
        ``(t, f, y)`` [s, N, m]; the force's RMS is about ``k * 1 mm``.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * RATE)) + 1
    t = np.arange(n) / RATE
    w, c = multisine_lines(rng, band, lines)
    H = 1.0 / (k - m * w**2 + 1j * b * w)
    f = np.zeros(n)
    yp = np.zeros(n)
    for i in range(0, lines, 50):
        E = np.exp(1j * np.outer(t, w[i : i + 50]))
        f += (E @ c[i : i + 50]).real
        yp += (E @ (c[i : i + 50] * H[i : i + 50])).real
    lam = np.roots([m, b, k])  # homogeneous part: y(0) = y'(0) = 0
    y0, v0 = (c * H).real.sum(), (1j * w * c * H).real.sum()
    a = np.linalg.solve(np.array([[1, 1], lam]), np.array([-y0, -v0], dtype=complex))
    y = yp + (a[0] * np.exp(lam[0] * t) + a[1] * np.exp(lam[1] * t)).real
    scale = k * 1e-3
    f, y = f * scale, y * scale
    return t, f, y + noise * np.sqrt(np.mean(y**2)) * rng.standard_normal(n)


def rk4_record(
    m, b, k, force, *, duration=6.0, held=False, sub=20, seed=0, noise=1e-3, k_step=None
):
    """Classical RK4 at ``1 / (sub RATE)`` from rest, sampled at :data:`RATE`.

    Args:
        m: Mass [kg].
        b: Damping [N s/m].
        k: Stiffness [N/m].
        force: ``force(t)`` [N], evaluated at every RK stage time (an analytic force), or,
            with ``held``, once per sample period and held (a DAC).
        duration: [s].
        held: Hold the force over each sample period.
        sub: RK4 steps per sample.
        seed: Random seed of the noise.
        noise: Position noise std relative to the RMS position.
        k_step: ``(t_step, factor)``: ``k`` times ``factor`` from the sample ``t_step`` on
            (a sample time, so the step falls on an RK step), or None.

    Returns:
        ``(t, f, y)`` [s, N, m].
    """
    n = int(round(duration * RATE)) + 1
    h = 1.0 / RATE / sub
    t = np.arange(n) / RATE
    stages = np.arange(2 * (n - 1) * sub + 1) * (h / 2)
    fs = np.repeat(force(t[:-1]), 2 * sub) if held else force(stages)
    fs = np.asarray(fs, dtype=float) / m
    c = -b / m
    j_step = (n - 1) * sub if k_step is None else int(round(k_step[0] * RATE)) * sub
    y = v = 0.0
    out = np.zeros(n)
    for j in range((n - 1) * sub):
        a = -k / m if j < j_step else -k * k_step[1] / m
        f0 = fs[2 * j]
        fh = fs[2 * j + 1]
        f1 = fs[2 * j + 2] if not held else f0
        k1y, k1v = v, a * y + c * v + f0
        k2y = v + 0.5 * h * k1v
        k2v = a * (y + 0.5 * h * k1y) + c * k2y + fh
        k3y = v + 0.5 * h * k2v
        k3v = a * (y + 0.5 * h * k2y) + c * k3y + fh
        k4y = v + h * k3v
        k4v = a * (y + h * k3y) + c * k4y + f1
        y += h / 6 * (k1y + 2 * k2y + 2 * k3y + k4y)
        v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if (j + 1) % sub == 0:
            out[(j + 1) // sub] = y
    rng = np.random.default_rng(seed)
    f = force(t)
    return t, f, out + noise * np.sqrt(np.mean(out**2)) * rng.standard_normal(n)


def linear_chirp(f0_hz, f1_hz, duration, amplitude):
    """``force(t)`` of a linear chirp from ``f0_hz`` to ``f1_hz`` over ``duration``.

    Args:
        f0_hz: Start frequency [Hz].
        f1_hz: End frequency [Hz].
        duration: [s].
        amplitude: [N].
    """

    def force(t):
        return amplitude * np.sin(2 * np.pi * (f0_hz * t + 0.5 * (f1_hz - f0_hz) / duration * t**2))

    return force


def dac_force(amplitude, seed, duration):
    """``force(t)`` of a random force held over each sample period (a DAC).

    Args:
        amplitude: Standard deviation [N].
        seed: Random seed.
        duration: [s].
    """
    values = amplitude * np.random.default_rng(seed).standard_normal(int(duration * RATE) + 2)

    def force(t):
        return values[np.round(np.asarray(t) * RATE).astype(int)]

    return force


def periodic_record(m, b, k, *, samples=10000, band=(1.0, 400.0), lines=200, seed=0, noise=1e-3):
    """The analytic steady state under a multisine whose lines fall on the record's DFT bins
    (a record of whole periods: no transient, no leakage), sampled at :data:`RATE`.

    On such a record the frequency fit's model is exact (its transient terms are zero), so
    its uncertainty and its band test can be checked at their nominal rates.

    Args:
        m: Mass [kg].
        b: Damping [N s/m].
        k: Stiffness [N/m].
        samples: Record length [samples].
        band: Band of the lines [Hz].
        lines: Number of lines.
        seed: Random seed (lines and noise).
        noise: Position noise std relative to the RMS position.

    Returns:
        ``(t, f, y)`` [s, N, m].
    """
    rng = np.random.default_rng(seed)
    t = np.arange(samples) / RATE
    span = samples / RATE
    on = rng.choice(np.arange(int(band[0] * span) + 1, int(band[1] * span)), lines, replace=False)
    w = 2 * np.pi * on / span
    c = rng.standard_normal(lines) * np.exp(1j * rng.uniform(0, 2 * np.pi, lines))
    H = 1.0 / (k - m * w**2 + 1j * b * w)
    E = np.exp(1j * np.outer(t, w))
    f = (E @ c).real * k * 1e-3
    y = (E @ (c * H)).real * k * 1e-3
    return t, f, y + noise * np.sqrt(np.mean(y**2)) * rng.standard_normal(samples)
