"""Numerical constants platvib uses in more than one module (one definition each).

Base layer: importable from every layer, imports nothing.
"""

from __future__ import annotations

import math

__all__ = ["TWO_PI"]

#: ``2 pi``: angular frequency [rad/s] = ``TWO_PI`` * frequency [Hz].
TWO_PI = 2.0 * math.pi
