"""ISO 2631-1 frequency weighting W_k (vertical whole-body vibration) of an acceleration.

The weighting is the product of four analogue filters of ISO 2631-1:1997, Annex A, with
``s = i 2 pi f``:

- band limiting, a 2nd-order Butterworth high-pass at ``f1 = 0.4 Hz`` and low-pass at
  ``f2 = 100 Hz`` (``Q1 = Q2 = 1/sqrt(2)``):
  ``H_h = s^2 / (s^2 + w1 s / Q1 + w1^2)``, ``H_l = w2^2 / (s^2 + w2 s / Q2 + w2^2)``;
- the acceleration-velocity transition (``f3 = f4 = 12.5 Hz``, ``Q4 = 0.63``):
  ``H_t = (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2)``;
- the upward step (``f5 = 2.37 Hz``, ``Q5 = 0.91``, ``f6 = 3.35 Hz``, ``Q6 = 0.91``):
  ``H_s = (s^2 + w5 s / Q5 + w5^2) / (s^2 + w6 s / Q6 + w6^2)``, which rises from
  ``(f5 / f6)^2`` (about 0.5) below 2 Hz to 1 above 4 Hz.

``|W_k| = |H_h H_l H_t H_s|`` reproduces the standard's tabulated factors (0.482 at 1 Hz,
1.054 at 6.3 Hz, 0.0887 at 100 Hz, ...) to the three digits they are given with.
The band limiting is scipy's ``butter(2, ..., analog=True)`` pair (to 1e-12:
``tests/test_control_discretisation.py``); it is written out with the other factors because
the standard defines W_k by these formulas and its parameter table.

Example:
    >>> round(float(wk_magnitude(6.3)), 3)
    1.054
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["WK_PARAMETERS", "wk_response", "wk_magnitude"]

#: Parameters of W_k (ISO 2631-1:1997, Table A.1): corner frequencies [Hz] and quality factors.
WK_PARAMETERS = {
    "f1": 0.4,
    "f2": 100.0,
    "q1": 1.0 / math.sqrt(2.0),
    "q2": 1.0 / math.sqrt(2.0),
    "f3": 12.5,
    "f4": 12.5,
    "q4": 0.63,
    "f5": 2.37,
    "q5": 0.91,
    "f6": 3.35,
    "q6": 0.91,
}


def wk_response(frequency_hz) -> np.ndarray:
    """Complex W_k weighting (acceleration in, weighted acceleration out) [1].

    Args:
        frequency_hz: Frequencies [Hz] (any shape).

    Returns:
        The complex weighting at each frequency.
    """
    p = WK_PARAMETERS
    s = 2j * math.pi * np.asarray(frequency_hz, dtype=float)
    w1, w2, w3, w4, w5, w6 = (2.0 * math.pi * p[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6"))
    high = s * s / (s * s + w1 * s / p["q1"] + w1 * w1)
    low = w2 * w2 / (s * s + w2 * s / p["q2"] + w2 * w2)
    transition = (1.0 + s / w3) / (1.0 + s / (p["q4"] * w4) + (s / w4) ** 2)
    step = (s * s + w5 * s / p["q5"] + w5 * w5) / (s * s + w6 * s / p["q6"] + w6 * w6)
    return high * low * transition * step


def wk_magnitude(frequency_hz) -> np.ndarray:
    """``|W_k|`` at each frequency [1] (see :func:`wk_response`).

    Args:
        frequency_hz: Frequencies [Hz] (any shape).
    """
    return np.abs(wk_response(frequency_hz))
