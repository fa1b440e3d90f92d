"""Records for the estimation tests and benchmark, made with scipy alone (issue 24).

Nothing here is shared with :mod:`platvib.apps.estimation` (its discretisation, its truth
module or its demo): the generators are

- ``dac``: the force samples held over each sample period (a DAC); the response is scipy's
  exact zero-order-hold discretisation (``scipy.signal.cont2discrete``, a matrix
  exponential) run by ``scipy.signal.dlsim``;
- ``continuous``: the force is a continuous multisine on the grid of a period twice the
  record (so the record is not periodic); its samples and the steady-state response are
  inverse FFTs (exact for lines below the Nyquist frequency), and the start from rest is
  the analytic free response that cancels the steady state's initial position and velocity;
- ``rk4``: classical Runge-Kutta at a step ``substeps`` times finer than the sample interval,
  for a nonlinear (cubic) spring under a held force.

The force spectrum is ``white`` (flat to 0.45 f_s) or ``band`` (flat to ``f_band``). Sensor
noise: Gaussian, ``noise`` times the RMS of the clean channel.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

TOP_WHITE = 0.45  # highest line of a white force, as a fraction of the sample rate


def _force_spectrum(rng, n_fft: int, rate: float, kind: str, f_band: float) -> np.ndarray:
    freqs = np.fft.rfftfreq(n_fft, 1.0 / rate)
    top = TOP_WHITE * rate if kind == "white" else f_band
    c = rng.standard_normal(freqs.size) + 1j * rng.standard_normal(freqs.size)
    c[(freqs <= 0) | (freqs > top)] = 0.0
    return c


def _held_samples(rng, n: int, rate: float, kind: str, f_band: float) -> np.ndarray:
    """Force samples: white Gaussian, or that low-passed by an 8th-order Butterworth."""
    u = rng.standard_normal(n + 2000)
    if kind == "band":
        sos = scipy.signal.butter(8, f_band, fs=rate, output="sos")
        u = scipy.signal.sosfilt(sos, u)
    return u[2000:]


def state_space(k: float, b: float, m: float, extra=None):
    """``(A, B, C)`` of the measured mass; ``extra = (m2, k2, b2)`` hangs a second mass on it."""
    if extra is None:
        A = np.array([[0.0, 1.0], [-k / m, -b / m]])
        B = np.array([[0.0], [1.0 / m]])
        C = np.array([[1.0, 0.0]])
        return A, B, C
    m2, k2, b2 = extra
    # states y1, y2, v1, v2
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, :] = [-(k + k2) / m, k2 / m, -(b + b2) / m, b2 / m]
    A[3, :] = [k2 / m2, -k2 / m2, b2 / m2, -b2 / m2]
    B = np.array([[0.0], [0.0], [1.0 / m], [0.0]])
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    return A, B, C


def dac_response(t, f, systems) -> np.ndarray:
    """Exact response to a held force; ``systems`` is ``[(t_from, (A, B, C)), ...]``
    (a parameter that changes at ``t_from``; the state carries over)."""
    h = float(t[1] - t[0])
    y = np.empty(t.size)
    x = np.zeros(systems[0][1][0].shape[0])
    starts = [int(np.searchsorted(t, ts)) for ts, _ in systems] + [t.size]
    for (_, (A, B, C)), a, e in zip(systems, starts[:-1], starts[1:]):
        Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, np.zeros((1, 1))), h, "zoh")
        _, yy, xx = scipy.signal.dlsim((Ad, Bd, Cd, Dd, h), f[a:e], x0=x)
        y[a:e] = yy[:, 0]
        x = Ad @ xx[-1] + Bd[:, 0] * f[e - 1]
    return y


def record(
    k=8000.0,
    b=12.0,
    m=2.0,
    *,
    rate=1000.0,
    duration=20.0,
    force="white",
    hold="dac",
    f_band=None,
    noise=1e-3,
    force_noise=0.0,
    seed=0,
    step=None,
    extra=None,
):
    """A record ``(t, f, y)`` of ``m y'' + b y' + k y = f`` (module docstring).

    Args:
        force: ``"white"`` or ``"band"`` (to ``f_band``, default 3 f_n).
        hold: ``"dac"`` (exact zero-order hold) or ``"continuous"`` (analytic multisine).
        step: ``(t_s, k_after)``: the stiffness changes at ``t_s`` (``dac`` only).
        extra: ``(m2, k2, b2)``: a second mass on a spring and damper hangs on the first.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    fn = math.sqrt(k / m) / (2 * math.pi)
    f_band = f_band or min(3 * fn, 0.4 * rate)
    if hold == "dac":
        f = _held_samples(rng, n, rate, force, f_band)
        systems = [(0.0, state_space(k, b, m, extra))]
        if step is not None:
            systems.append((step[0], state_space(step[1], b, m, extra)))
        y = dac_response(t, f, systems)
    elif hold == "continuous":
        if step is not None or extra is not None:
            raise ValueError("continuous records are 1-DOF and constant")
        n_fft = 2 * n
        c = _force_spectrum(rng, n_fft, rate, force, f_band)
        w = 2 * math.pi * np.fft.rfftfreq(n_fft, 1.0 / rate)
        H = 1.0 / (k - m * w**2 + 1j * b * w)
        f = np.fft.irfft(c, n_fft)[:n]
        ys = np.fft.irfft(c * H, n_fft)
        vs = np.fft.irfft(1j * w * c * H, n_fft)
        y0, v0 = ys[0], vs[0]
        # free response with y(0) = y0, y'(0) = v0 (subtracted: the record starts at rest)
        sig = b / (2 * m)
        wd = math.sqrt(k / m - sig**2)
        free = np.exp(-sig * t) * (y0 * np.cos(wd * t) + (v0 + sig * y0) / wd * np.sin(wd * t))
        y = ys[:n] - free
    else:
        raise ValueError(hold)
    scale = 1.0 / np.sqrt(np.mean(f**2))
    f = f * scale * k * 1e-3  # about 1 mm of static deflection
    y = y * scale * k * 1e-3
    y = y + noise * np.sqrt(np.mean(y**2)) * rng.standard_normal(n)
    if force_noise:
        f = f + force_noise * np.sqrt(np.mean(f**2)) * rng.standard_normal(n)
    return t, f, y


def cubic_record(
    k=8000.0, b=12.0, m=2.0, *, cubic=0.3, rate=1000.0, duration=8.0, noise=1e-3, seed=0, substeps=8
):
    """``m y'' + b y' + k y (1 + cubic (y / y_rms)^2) = f`` under a white held force: the
    spring is ``cubic`` stiffer at the RMS deflection of the linear response (RK4)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    f = rng.standard_normal(n)
    f *= k * 1e-3 / np.sqrt(np.mean(f**2))
    y_lin = dac_response(t, f, [(0.0, state_space(k, b, m))])
    a = cubic / np.mean(y_lin**2)
    h = 1.0 / (rate * substeps)

    def acc(y, v, u):
        return (u - b * v - k * y * (1.0 + a * y * y)) / m

    y = np.empty(n)
    p = v = 0.0
    for i in range(n):
        y[i] = p
        u = f[i]
        for _ in range(substeps):
            k1p, k1v = v, acc(p, v, u)
            k2p, k2v = v + 0.5 * h * k1v, acc(p + 0.5 * h * k1p, v + 0.5 * h * k1v, u)
            k3p, k3v = v + 0.5 * h * k2v, acc(p + 0.5 * h * k2p, v + 0.5 * h * k2v, u)
            k4p, k4v = v + h * k3v, acc(p + h * k3p, v + h * k3v, u)
            p += h / 6 * (k1p + 2 * k2p + 2 * k3p + k4p)
            v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    y = y + noise * np.sqrt(np.mean(y**2)) * rng.standard_normal(n)
    return t, f, y


def chirp_record(
    k=1e6,
    b=20.0,
    m=1.0,
    *,
    rate=1000.0,
    duration=6.0,
    f0=None,
    f1=None,
    noise=1e-3,
    seed=0,
    substeps=20,
):
    """A continuous linear chirp ``f0 -> f1`` (default f_n / 5 to 0.4 f_s), by
    ``scipy.integrate.solve_ivp`` (DOP853, tight tolerances) sampled at the record's times."""
    from scipy.integrate import solve_ivp

    rng = np.random.default_rng(seed)
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    fn = math.sqrt(k / m) / (2 * math.pi)
    f0 = f0 or fn / 5
    f1 = f1 or 0.4 * rate
    amp = k * 1e-3
    rate_c = (f1 - f0) / duration

    def force(tt):
        return amp * np.sin(2 * math.pi * (f0 * tt + 0.5 * rate_c * tt * tt))

    def rhs(tt, x):
        return [x[1], (force(tt) - b * x[1] - k * x[0]) / m]

    sol = solve_ivp(
        rhs,
        (0.0, t[-1]),
        [0.0, 0.0],
        method="DOP853",
        t_eval=t,
        rtol=1e-11,
        atol=1e-14 * amp / k,
        max_step=1.0 / (rate * substeps),
    )
    y = sol.y[0]
    y = y + noise * np.sqrt(np.mean(y**2)) * rng.standard_normal(n)
    return t, force(t), y
