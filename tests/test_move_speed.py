"""The move module's fast paths give the numbers of the direct computations."""

import math

import numpy as np

from platvib.apps.move.response import Decay
from platvib.apps.move.shapers import (
    Mode,
    optimised,
    optimised_family,
    residual_vibration,
    zv,
    zvd,
)


def test_decay_merges_conjugate_pairs_exactly():
    rng = np.random.default_rng(4)
    lam = np.array([-1 + 10j, -2.0, -1 - 10j, -0.5 + 3j, -0.5 - 3j, -0.1 + 3j, -0.1 - 3j])
    c = rng.normal(size=(3, lam.size)) + 1j * rng.normal(size=(3, lam.size))  # not conjugate
    tau = np.linspace(0.0, 4.0, 301)
    direct = (c @ np.exp(lam[:, None] * tau[None, :])).real
    merged = Decay(lam, c)
    assert merged._merged[0].size == 4  # three pairs as one term each, the real one kept
    np.testing.assert_allclose(merged.at(tau), direct, rtol=0, atol=1e-12)


def test_zv_convolved_with_itself_is_zvd():
    mode = Mode(frequency_hz=3.0, zeta=0.05)
    both, ref = zv(mode).convolve(zv(mode)), zvd(mode)
    np.testing.assert_allclose(both.times_s, ref.times_s, rtol=0, atol=1e-15)
    np.testing.assert_allclose(both.amplitudes, ref.amplitudes, rtol=0, atol=1e-15)


def test_family_is_the_single_designs_and_meets_its_bound():
    modes = [
        Mode(2.0, 0.03, 1.0),
        Mode(7.0, 0.05, 0.4),
        Mode(120.0, 0.05, 0.01),  # weak and fast: does not set the grid
    ]
    vtols = (0.03, 0.05)
    family = optimised_family(modes, vtols, robustness=0.2)
    for vtol, found in zip(vtols, family):
        alone = optimised(modes, robustness=0.2, vtol=vtol)
        np.testing.assert_array_equal(found.times_s, alone.times_s)
        np.testing.assert_array_equal(found.amplitudes, alone.amplitudes)
        weighted = sum(
            m.weight
            * residual_vibration(
                found.times_s,
                found.amplitudes,
                2 * math.pi * m.frequency_hz * np.linspace(0.8, 1.2, 81),
                m.zeta,
            ).max()
            for m in modes
        )
        assert weighted <= vtol
    assert family[1].duration <= family[0].duration
    capped = optimised_family(modes, vtols, robustness=0.2, shorter_than=0.5 * family[1].duration)
    assert capped == [None, None]
