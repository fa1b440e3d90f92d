"""The move module's fast paths give the numbers of the direct computations."""

import math

import numpy as np
import pytest

from platvib.apps.move.response import Decay
from platvib.apps.move.shapers import (
    Mode,
    OptimisedSearch,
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


def test_certified_peaks_of_many_decays_against_a_dense_evaluation():
    """decay_peaks (branch and bound) against the function itself on a dense grid, refined
    around its largest sample: equal to 1e-9 of the peak, per output and as the maximum."""
    from platvib.apps.move.response import decay_peaks

    rng = np.random.default_rng(11)
    n_v, n_p, m = 6, 3, 5
    freq = rng.uniform(2.0, 40.0, (n_v, m)) * 2 * math.pi
    zeta = rng.uniform(0.01, 0.2, (n_v, m))
    lam = -zeta * freq + 1j * freq * np.sqrt(1 - zeta**2)
    coeff = rng.normal(size=(n_v, n_p, m)) + 1j * rng.normal(size=(n_v, n_p, m))
    coeff *= 10.0 ** rng.uniform(-3, 0, (n_v, 1, m))  # weak and strong modes
    got = decay_peaks(lam, coeff)
    top = decay_peaks(lam, coeff, per_output=False)
    tau = np.linspace(0.0, 60.0, 300001)  # every mode decayed under 1e-6 by the end
    for v in range(n_v):
        y = np.abs((coeff[v] @ np.exp(lam[v][:, None] * tau[None, :])).real)
        for r in range(n_p):
            k = int(np.argmax(y[r]))
            fine = np.linspace(tau[max(k - 1, 0)], tau[min(k + 1, tau.size - 1)], 4001)
            ref = max(y[r, k], np.abs((coeff[v, r] @ np.exp(lam[v][:, None] * fine)).real).max())
            assert abs(got[v, r] - ref) <= 1e-9 * ref
        assert top[v] == pytest.approx(got[v].max(), rel=1e-9)


def test_the_shortest_grid_search_is_the_first_grid_that_meets_the_target():
    """OptimisedSearch.shortest (interpolation, bisection, doubling) against a linear scan
    of the same programmes."""
    modes = [Mode(3.0, 0.05, 1.0), Mode(11.0, 0.08, 0.5)]
    search = OptimisedSearch(modes, robustness=0.2)
    for vtol in (0.065, 0.05, 0.03):
        found = search.shortest(vtol)
        target = 0.8 * vtol * math.cos(math.pi / 8)
        n = search.start
        while search.solve(n)[0] > target:
            n += 1
        assert found is search.shaper(n)
        assert search.shortest(vtol, shorter_than=(n - 1) * search.dt) is None


@pytest.mark.slow
def test_auto_chooses_what_checking_every_candidate_in_order_chooses():
    """auto designs lazily (closed forms first, the optimised ones only up to them); the
    choice is the exhaustive one: every candidate designed, sorted by duration, the first
    that meets the limits."""
    from platvib.analysis.linear import linearize
    from platvib.apps.move.plan import (
        AUTO_CANDIDATES,
        RATIO_LIMIT,
        independent_ratios,
        plan_move,
        robust_ratios,
        shaped_modes,
        system_for,
    )
    from platvib.apps.move.profiles import rest_to_rest
    from platvib.apps.move.shapers import design
    from platvib.model.spec import load_model

    spec = load_model("paper")
    rng = np.random.default_rng(5)
    base = rest_to_rest(1.0, 0.8, 2.0)
    factors = np.linspace(0.8, 1.2, 9)
    for _ in range(3):
        lin = linearize(spec, rng.uniform(-1.5, 1.5, 6))
        got = plan_move(lin, "x", distance=1.0, vmax=0.8, amax=2.0, compare_jerk_limited=False)
        system = system_for(lin, "x")
        modes = shaped_modes(system, base)
        every = [design(n, modes, robustness=0.2, **kw) for n, kw in AUTO_CANDIDATES]
        chosen = None
        for s in sorted(every, key=lambda s: s.duration):
            ok = True
            for s_r, u_r in (
                robust_ratios(system, base, s, factors),
                independent_ratios(system, base, s, 0.2),
            ):
                ok &= bool(np.all(s_r <= np.maximum(RATIO_LIMIT * u_r, 1e-4)))
            if ok:
                chosen = s
                break
        assert chosen is not None and got.robustness["meets"]
        np.testing.assert_allclose(got.shaper.times_s, chosen.times_s, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.shaper.amplitudes, chosen.amplitudes, rtol=0, atol=1e-9)


def test_residuals_at_poses_are_plan_moves():
    """The stacked path over poses gives each pose's plan_move figures."""
    from platvib.analysis.linear import linearize
    from platvib.apps.move.plan import plan_move
    from platvib.apps.move.stacked import residuals_at_poses
    from platvib.model.spec import load_model

    spec = load_model("paper")
    rng = np.random.default_rng(9)
    lins = [linearize(spec, rng.uniform(-1.5, 1.5, 6)) for _ in range(4)]
    move = dict(distance=1.0, vmax=0.8, amax=2.0)
    for shaper in ("zvd", "ei"):
        many = residuals_at_poses(lins, "x", **move, shaper=shaper)
        for i, lin in enumerate(lins):
            one = plan_move(lin, "x", **move, shaper=shaper, compare_jerk_limited=False)
            # an output the move barely reaches (1e-20 m) differs by rounding: absolute to
            # 1e-9 of the pose's largest
            floor = 1e-9 * float(np.max(one.unshaped_residual))
            np.testing.assert_allclose(many["residual"][i], one.residual, rtol=1e-9, atol=floor)
            np.testing.assert_allclose(
                many["unshaped_residual"][i], one.unshaped_residual, rtol=1e-9, atol=floor
            )
            assert many["move_time_s"][i] == pytest.approx(one.move_time_s, rel=1e-12)


#: (robustness, tolerance, what plan_move's choices at the five poses cover: the premise)
AUTO_CASES = {
    "default": (0.2, 1e-4, lambda c: ("opt", True) in c and any(n != "opt" for n, _ in c)),
    "no-floor": (0.2, 1e-12, lambda c: all(m for _, m in c)),
    "none-meets": (0.6, 1e-12, lambda c: any(not m for _, m in c) and any(m for _, m in c)),
    "unshaped-settles": (0.2, 1e-2, lambda c: c == {("none", True)}),
}


@pytest.mark.parametrize("case", list(AUTO_CASES))
def test_auto_at_poses_is_plan_moves_choice(case):
    """The stacked auto (its checks of many poses in one peak search) chooses at each pose
    the shaper plan_move's auto chooses, with plan_move's residuals and move time: at the
    issue's robustness (an optimised and a closed-form choice), without a residual floor,
    where no candidate meets the limits at some poses (the lowest worst ratio) and where the
    unshaped move already settles within the tolerance."""
    from platvib.analysis.linear import linearize
    from platvib.apps.move.plan import plan_move
    from platvib.apps.move.stacked import auto_at_poses
    from platvib.model.spec import load_model

    robustness, tolerance, premise = AUTO_CASES[case]
    spec = load_model("paper")
    rng = np.random.default_rng(13)
    lins = [linearize(spec, rng.uniform(-1.5, 1.5, 6)) for _ in range(5)]
    move = dict(distance=1.0, vmax=0.8, amax=2.0)
    many = auto_at_poses(lins, "x", **move, robustness=robustness, tolerance=tolerance)
    chosen = set()
    for i, lin in enumerate(lins):
        one = plan_move(
            lin, "x", **move, robustness=robustness, tolerance=tolerance,
            compare_jerk_limited=False,
        )  # fmt: skip
        got = many["shapers"][i]
        if one.shaper is None:
            assert got is None
        else:
            assert got is not None and got.name == one.shaper.name
            np.testing.assert_allclose(got.times_s, one.shaper.times_s, rtol=0, atol=1e-12)
            np.testing.assert_allclose(got.amplitudes, one.shaper.amplitudes, rtol=0, atol=1e-9)
        assert bool(many["meets"][i]) == bool(one.robustness["meets"])
        floor = 1e-9 * float(np.max(one.unshaped_residual))
        np.testing.assert_allclose(many["residual"][i], one.residual, rtol=1e-9, atol=floor)
        np.testing.assert_allclose(
            many["unshaped_residual"][i], one.unshaped_residual, rtol=1e-9, atol=floor
        )
        assert many["move_time_s"][i] == pytest.approx(one.move_time_s, rel=1e-12)
        chosen.add((one.shaper.name if one.shaper else "none", bool(one.robustness["meets"])))
    assert premise(chosen), chosen


def test_auto_at_poses_refuses_what_plan_move_refuses():
    """A robustness out of range, a tolerance under the floor and a statically unstable pose
    (a soft shoulder under gravity) are refused as plan_move refuses them."""
    import dataclasses

    from platvib.analysis.linear import linearize
    from platvib.apps.move.stacked import auto_at_poses
    from platvib.errors import ArgumentError, UnstableError
    from platvib.model.spec import load_model

    spec = load_model("paper").rigid()
    move = dict(distance=1.0, vmax=0.5, amax=1.0)
    lin = linearize(spec, [0.0, 1.2, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ArgumentError, match=r"\[0, 0.9\)"):
        auto_at_poses([lin], "x", **move, robustness=0.95)
    with pytest.raises(ArgumentError, match="at least"):
        auto_at_poses([lin], "x", **move, tolerance=0.0)
    links = list(spec.links)
    soft = dataclasses.replace(links[1], stiffness=links[1].stiffness * 1e-4)
    spec = dataclasses.replace(spec, links=(links[0], soft, *links[2:]))
    leaning = linearize(spec, [0.0, -1.2, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(UnstableError, match="statically unstable"):
        auto_at_poses([lin, leaning], "x", **move)
