"""The linear drive response against the nonlinear simulator (Pinocchio dynamics on a
prescribed planar base: CRBA and RNEA of the full configuration, no linearisation)."""

from __future__ import annotations

import numpy as np
import pytest

from platvib.analysis.linear import linearize
from platvib.apps.move.plan import system_for
from platvib.apps.move.profiles import rest_to_rest
from platvib.apps.simulate.drive import simulate_drive
from platvib.model.spec import load_model


@pytest.mark.parametrize("axis, vmax", [("x", 0.2), ("yaw", 0.02)])
def test_small_amplitude_drive_matches_the_linear_response_within_2_percent(axis, vmax):
    """Small amplitude: the geometry barely changes and (yaw) the centrifugal load
    ``w^2 r``, second order in the yaw rate, is small beside ``alpha r``."""
    lin = linearize(load_model("paper"))
    prof = rest_to_rest(0.01, vmax, 0.3)
    t = np.linspace(0.0, prof.duration + 0.4, 121)
    sim = simulate_drive(lin, axis, prof, t)
    ref = system_for(lin, axis).history(prof, t)
    scale = np.abs(ref).max(axis=1)
    err = np.abs(sim.tool_deviation - ref).max(axis=1) / scale
    assert np.all(err <= 0.02), err
