"""Bumps and road profiles in time, against solve_ivp of the second-order equations.

The reference integrates ``M q'' + C q' + K q = sum_k (B_m w_k'' + B_c w_k' + B_k w_k)`` with
``w_k`` piecewise linear: smooth between breakpoints (solve_ivp, DOP853, rtol 1e-12), and at
each breakpoint the velocity jump ``M^-1 B_m dw_k'`` of the impulse in ``w_k''``. Outputs
``y = E q + D w`` (no state transformation shared with the module).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from platvib.analysis.linear import linearize
from platvib.apps.move.ground import bump_profile, ground_response, road_from_csv
from platvib.errors import ArgumentError
from platvib.model.platform import rocking, wheel_delays
from platvib.model.spec import load_model


def _reference(lin, s, h, speed, times, outputs):
    b_m, b_c, b_k, _ = lin.input_matrices()
    rows, direct = lin.output_map_inputs(outputs)
    delays = wheel_delays(lin.spec, speed)
    knots_k = [s / speed + dk for dk in delays]
    knots = np.unique(np.concatenate([[0.0], *knots_k, times]))
    n = lin.n
    minv = np.linalg.inv(lin.M)

    def w_and_slope(t, side):
        w, dw = np.zeros(len(delays)), np.zeros(len(delays))
        for k, tk in enumerate(knots_k):
            w[k] = np.interp(t, tk, h, left=0.0, right=0.0)
            i = np.searchsorted(tk, t, side=side)
            if 0 < i < tk.size:
                dw[k] = (h[i] - h[i - 1]) / (tk[i] - tk[i - 1])
        return w, dw

    x = np.zeros(2 * n)
    out = {}
    for j in range(knots.size):
        t0 = knots[j]
        _, slope_left = w_and_slope(t0, "left")
        _, slope_right = w_and_slope(t0, "right")
        x[n:] += minv @ (b_m @ (slope_right - slope_left))  # the impulse of w''
        w0, _ = w_and_slope(t0, "right")
        out[t0] = rows @ x[:n] + direct @ w0
        if j + 1 == knots.size:
            break
        t1 = knots[j + 1]

        def rhs(t, z, t0=t0, w0=w0, slope=slope_right):
            w = w0 + slope * (t - t0)
            f = b_c @ slope + b_k @ w
            return np.concatenate([z[n:], minv @ (f - lin.C @ z[n:] - lin.K @ z[:n])])

        x = solve_ivp(rhs, (t0, t1), x, method="DOP853", rtol=1e-12, atol=1e-16).y[:, -1]
    return np.array([out[t] for t in times]).T


@pytest.mark.parametrize("variant", ["rocking-isolated", "heave-rigid"])
@pytest.mark.slow
def test_bump_against_solve_ivp(variant):
    spec = load_model("paper")
    if variant.startswith("rocking"):
        spec = rocking(spec, [(sx * 0.4, sy * 0.3, -0.15) for sx in (1, -1) for sy in (1, -1)])
    lin = linearize(spec, rigid=variant.endswith("rigid"))
    s, h = bump_profile(0.01, 0.2, points=16)
    outputs = ("ee_x", "ee_z", "theta2")
    res = ground_response(lin, s, h, 1.5, outputs=outputs, step_s=2e-3)
    times = res.time_s[::25][:40]
    ref = _reference(lin, s, h, 1.5, times, outputs)
    got = res.values[:, ::25][:, :40]
    scale = np.max(np.abs(ref), axis=1, keepdims=True)
    np.testing.assert_allclose(got, ref, atol=1e-8 * float(scale.max()))
    assert np.all(res.peak >= np.max(np.abs(res.values), axis=1) * (1 - 1e-12))


def test_road_csv_must_be_level_at_both_ends(tmp_path):
    path = tmp_path / "road.csv"
    path.write_text("distance_m,height_m\n0,0\n1,0.01\n2,0.005\n")
    with pytest.raises(ArgumentError, match="height 0"):
        road_from_csv(str(path))
    path.write_text("distance_m,height_m\n0,0\n1,0.01\n2,0\n")
    s, h = road_from_csv(str(path))
    assert s.tolist() == [0, 1, 2] and h[1] == 0.01
