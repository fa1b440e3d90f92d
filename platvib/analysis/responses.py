"""Responses of a rocking platform to ground profiles: per-track responses, PSDs, RMS.

The travelling profile (:mod:`platvib.model.platform`) delays each wheel behind the front
axle; left and right tracks share one PSD ``S`` and the cross-PSD ``gamma S``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from platvib.errors import ArgumentError
from platvib.model.platform import (
    TRAVELLING,
    TWO_PI,
    input_weights,
    track_index,
    travelling_weights,
)
from platvib.model.spec import ModelSpec

__all__ = [
    "check_coherence",
    "power_transmissibility",
    "response_psd",
    "rms_response",
    "track_responses",
]


def track_responses(spec: ModelSpec, h_wheels: np.ndarray, omega: np.ndarray, speed: float):
    """Responses to the left and the right track's profile, ``(outputs, 2, F)``.

    Args:
        spec: The model.
        h_wheels: Single-wheel responses, ``(outputs, N, F)``.
        omega: Angular frequencies [rad/s].
        speed: Travel speed [m/s].
    """
    weights = travelling_weights(spec, omega, speed)
    side = track_index(spec)
    out = np.zeros((h_wheels.shape[0], 2, h_wheels.shape[2]), dtype=complex)
    for s in (0, 1):
        mask = side == s
        out[:, s] = np.einsum("pnf,nf->pf", h_wheels[:, mask], weights[mask])
    return out


def response_psd(
    spec: ModelSpec,
    h_wheels: np.ndarray,
    omega: np.ndarray,
    speed: float,
    track_psd: np.ndarray | float,
    coherence: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Output PSD of the travelling profile with the left-right cross-spectrum.

    ``S_y = S (|H_L|^2 + |H_R|^2 + 2 gamma Re(H_L conj(H_R)))`` with ``H_L``, ``H_R`` the
    responses to each track (wheel delays included).

    Args:
        spec: The model.
        h_wheels: Single-wheel responses, ``(outputs, N, F)``.
        omega: Angular frequencies [rad/s].
        speed: Travel speed [m/s].
        track_psd: One track's displacement PSD at each frequency [m^2/Hz].
        coherence: Left-right correlation coefficient, scalar or per frequency, in [0, 1].

    Returns:
        Output PSD, ``(outputs, F)`` [output unit^2 / Hz].
    """
    gamma = check_coherence(coherence)
    ht = track_responses(spec, h_wheels, omega, speed)
    hl, hr = ht[:, 0], ht[:, 1]
    power = np.abs(hl) ** 2 + np.abs(hr) ** 2 + 2.0 * gamma * np.real(hl * np.conj(hr))
    return np.asarray(track_psd, dtype=float) * power


def check_coherence(coherence: np.ndarray | float) -> np.ndarray:
    """The track coherence as an array; raises ArgumentError outside [0, 1].

    Args:
        coherence: Left-right correlation coefficient, scalar or per frequency.
    """
    gamma = np.asarray(coherence, dtype=float)
    if not np.all(np.isfinite(gamma)) or np.any(gamma < 0) or np.any(gamma > 1):
        raise ArgumentError(
            f"track coherence must be within [0, 1], got {coherence}", field="track_coherence"
        )
    return gamma


def power_transmissibility(
    spec: ModelSpec, h_wheels: np.ndarray, omega: np.ndarray, speed: float, coherence=1.0
) -> np.ndarray:
    """``sqrt(S_y / S)``: the magnitude that multiplies one track's spectrum, ``(outputs, F)``.

    With coherence 1 (identical tracks) it is ``|sum_i H_i exp(-i omega tau_i)|``.

    Args:
        spec: The model.
        h_wheels: Single-wheel responses, ``(outputs, N, F)``.
        omega: Angular frequencies [rad/s].
        speed: Travel speed [m/s].
        coherence: Left-right correlation coefficient in [0, 1].
    """
    return np.sqrt(response_psd(spec, h_wheels, omega, speed, 1.0, coherence))


def rms_response(
    lin,
    outputs: str | Sequence[str],
    frequency_hz: np.ndarray,
    track_psd: Callable[[np.ndarray], np.ndarray] | np.ndarray,
    speed: float | None = None,
    coherence: np.ndarray | float = 1.0,
    acceleration: bool = False,
    input: str | Sequence[complex] = TRAVELLING,
) -> np.ndarray:
    """RMS response to a random ground profile (trapezoidal rule on the given grid).

    Args:
        lin: The linear model.
        outputs: Output names.
        frequency_hz: Frequency grid [Hz]: the band of integration. Make it fine enough to
            resolve the resonances and the wheelbase notches (``platvib frf --iso-class``
            uses 4001 logarithmic points over its band).
        track_psd: One track's temporal displacement PSD [m^2/Hz], a function of the
            frequency [Hz] (e.g. ``platvib.analysis.excitation.iso8608("C", speed)``) or values on
            the grid.
        speed: Travel speed [m/s] (the travelling profile's wheel delays).
        coherence: Left-right track correlation coefficient, scalar or per frequency
            (travelling profile only; 1: one profile under both tracks).
        acceleration: RMS acceleration instead of displacement.
        input: ``"travelling"`` (default), or any input of :func:`input_weights` driven by
            the one profile (``"in-phase"``: every wheel the same ground at the same time).

    Returns:
        RMS per output [output unit, or per s^2].
    """
    from platvib.analysis.frf import frf_wheels

    freq = np.asarray(frequency_hz, dtype=float)
    names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    omega = TWO_PI * freq
    psd = track_psd(freq) if callable(track_psd) else np.asarray(track_psd, dtype=float)
    h_w = frf_wheels(lin, names, freq)
    if isinstance(input, str) and input == TRAVELLING:
        s_y = response_psd(lin.spec, h_w, omega, speed, psd, coherence)
    else:
        weights = input_weights(lin.spec, input, omega, speed=speed)
        if weights.ndim == 1:
            h = np.einsum("pkf,k->pf", h_w, weights)
        else:
            h = np.einsum("pkf,kf->pf", h_w, weights)
        s_y = psd * np.abs(h) ** 2
    if acceleration:
        s_y = s_y * omega**4
    return np.sqrt(np.trapezoid(s_y, freq, axis=-1))
