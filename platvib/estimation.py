"""Stiffness estimation from a record, the front door: ``from platvib.estimation import ...``.

The names a user calls, re-exported from :mod:`platvib.apps.estimation` (where they live).
"""

from __future__ import annotations

from platvib.apps.estimation import (
    METHODS,
    ObserverSettings,
    StiffnessObserver,
    estimate,
    estimate_record,
    frequency_fit,
    joint_estimate,
    load_csv,
    simulate,
)
from platvib.apps.estimation.truth import linear_chirp, multisine_lines, rk4_record

__all__ = [
    "METHODS",
    "ObserverSettings",
    "StiffnessObserver",
    "estimate",
    "estimate_record",
    "frequency_fit",
    "joint_estimate",
    "linear_chirp",
    "load_csv",
    "multisine_lines",
    "rk4_record",
    "simulate",
]
