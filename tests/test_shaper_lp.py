"""The optimised shaper's programme by the dense simplex (issue 21's speed): the minimum and
the amplitudes HiGHS finds on the same programme, the shortest grid a linear scan of HiGHS
solves finds, and a residual that a dense evaluation over the band keeps under the bound."""

import math

import numpy as np
import pytest

from platvib.apps.move.shapers import (
    Mode,
    OptimisedSearch,
    _DualSimplex,
    _highs,
    _lp_rows,
    optimised,
    residual_vibration,
)

#: Mode sets: one mode; two close ones; a strong pair with a weak fast one; four, two weak.
MODE_SETS = [
    [Mode(5.0, 0.02, 1.0)],
    [Mode(4.0, 0.05, 1.0), Mode(5.5, 0.08, 0.7)],
    [Mode(2.0, 0.03, 1.0), Mode(7.0, 0.05, 0.4), Mode(120.0, 0.05, 0.01)],
    [Mode(3.8, 0.2, 0.02), Mode(14.9, 0.09, 1.0), Mode(21.7, 0.11, 0.11), Mode(125, 0.1, 0.01)],
]


def _highs_minimum(rows, weights):
    """HiGHS's amplitudes, and their exact value on the programme (its weighted bound)."""
    a = np.clip(_highs(rows, weights), 0.0, None)
    a = a / a.sum()
    eps = (rows @ a).reshape(weights.size, -1).max(axis=1)
    return float(weights @ np.maximum(eps, 0.0)), a


@pytest.mark.parametrize("k", range(len(MODE_SETS)))
def test_dense_simplex_is_the_highs_optimum(k):
    """The same programme by HiGHS (linprog): the same minimum to 1e-9 and, where HiGHS's
    vertex is the optimum the simplex finds, the same amplitudes to 1e-7."""
    modes = MODE_SETS[k]
    search = OptimisedSearch(modes, robustness=0.2)
    for n in (search.start, search.start + 5, 2 * search.start):
        rows = _lp_rows(modes, search.dt * np.arange(n + 1), 0.2, 9, search.theta)
        lp = _DualSimplex(rows, search.weights)
        assert lp.run() and lp.optimal
        ref, a_ref = _highs_minimum(rows, search.weights)
        assert lp.lower <= lp.upper <= lp.lower * (1 + 1e-9)  # certified optimum
        assert lp.upper == pytest.approx(ref, rel=1e-7, abs=1e-12)
        assert lp.upper <= ref * (1 + 1e-9)  # never worse than HiGHS's
        assert lp.amplitudes.sum() == pytest.approx(1.0, rel=1e-12)
        assert lp.amplitudes.min() >= 0.0
        np.testing.assert_allclose(lp.amplitudes, a_ref, rtol=0, atol=1e-6)


@pytest.mark.parametrize("k", range(len(MODE_SETS)))
def test_optimised_is_as_short_as_a_highs_scan_and_meets_its_bound(k):
    """The shortest grid against a linear scan of HiGHS solves from the search's first grid
    (the code before this simplex): no longer, at most one step shorter (HiGHS's minimum is
    within its tolerances); its residual, evaluated on 801 frequencies of every band (not
    the programme's 9), weighted: under the bound, and at the programme's 9 frequencies under
    the 0.8 margin."""
    modes = MODE_SETS[k]
    vtol = 0.05
    found = optimised(modes, robustness=0.2, vtol=vtol)
    search = OptimisedSearch(modes, robustness=0.2)
    target = 0.8 * vtol * math.cos(math.pi / 8)
    n = search.start
    while True:
        rows = _lp_rows(modes, search.dt * np.arange(n + 1), 0.2, 9, search.theta)
        if _highs_minimum(rows, search.weights)[0] <= target:
            break
        n += 1
    steps = round(found.duration / search.dt)
    assert n - 1 <= steps <= n
    assert _band_residual(found, modes, 801) <= vtol
    assert _band_residual(found, modes, 9) <= 0.8 * vtol * (1 + 1e-9)


def test_a_search_decided_by_bounds_is_the_search_of_exact_minima():
    """The search decides most grids by the simplex's bounds without solving them: the same
    shortest grid as deciding each by its exact minimum (solve), at three bounds."""
    modes = MODE_SETS[2]
    fast = OptimisedSearch(modes, robustness=0.2)
    for vtol in (0.065, 0.05, 0.03):
        target = 0.8 * vtol * math.cos(math.pi / 8)
        got = fast.shortest(vtol)
        exact = OptimisedSearch(modes, robustness=0.2)
        n = exact.start
        while exact.solve(n)[0] > target:
            n += 1
        assert round(got.duration / fast.dt) == n
        np.testing.assert_allclose(got.amplitudes, exact.shaper(n).amplitudes, atol=1e-9)


def test_a_programme_too_large_for_the_dense_simplex_is_the_highs_one():
    """Modes far apart (2 and 100 Hz): a grid of 400 steps is over the dense simplex's size
    and HiGHS solves it (the same minimum as HiGHS on those rows); one of 100 steps is not."""
    modes = [Mode(2.0, 0.05, 1.0), Mode(100.0, 0.05, 0.5)]
    search = OptimisedSearch(modes, robustness=0.2)
    assert search._programme(400) is None
    assert search._programme(100) is not None
    for n in (100, 400):
        value, a = search.solve(n)
        rows = _lp_rows(modes, search.dt * np.arange(n + 1), 0.2, 9, search.theta)
        assert value == pytest.approx(_highs_minimum(rows, search.weights)[0], rel=1e-7)
        assert a.sum() == pytest.approx(1.0, rel=1e-12)


def _band_residual(shaper, modes, points: int) -> float:
    """The weighted sum over the modes of the largest residual vibration at ``points``
    frequencies across each mode's band 0.8-1.2 (the programme's bound)."""
    return sum(
        m.weight
        * residual_vibration(
            shaper.times_s,
            shaper.amplitudes,
            2 * math.pi * m.frequency_hz * np.linspace(0.8, 1.2, points),
            m.zeta,
        ).max()
        for m in modes
    )
