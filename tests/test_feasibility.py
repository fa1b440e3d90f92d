"""Poses the robot can take (issue 24.5): hand-placed poses, an independent brute force, and the
poses ``identify --design`` proposes.

The paper model: platform box 1.0 x 0.7 x 0.3 m about its CoM 0.2 m above the floor, the arm
mounted at that CoM (so the box is solid up to z = 0.2 m), shoulder 0.089 m above the mount,
upper arm 0.425 m, forearm 0.392 m, wrist offsets 0.109, 0.095, 0.082 m.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_mass_matrix import _dh, _rpy

from platvib.analysis.feasibility import LINK_RADIUS, arm_points, check_poses
from platvib.cli.main import main
from platvib.model.spec import load_model

PI = math.pi


@pytest.fixture(scope="module")
def paper():
    return load_model("paper")


def _chain(spec, q) -> np.ndarray:
    """Joint origins and tool by the seed paper's D-H product (not platvib's kinematics)."""
    frame = np.eye(4)
    frame[2, 3] = spec.platform.height
    mount = np.eye(4)
    mount[:3, :3] = _rpy(*spec.platform.mount_rpy)
    mount[:3, 3] = spec.platform.mount_xyz
    frame = frame @ mount
    pts = [frame[:3, 3].copy()]
    for link, qi in zip(spec.links, q):
        frame = frame @ _dh(link.theta + qi, link.d, link.a, link.alpha)
        pts.append(frame[:3, 3].copy())
    return np.array(pts)


# (pose, below the floor, in the platform, in self-collision); the comment says why
HAND = [
    # upper arm and forearm straight down through the platform's centre: tool at z = -0.53 m
    ((0, PI / 2, 0, 0, 0, 0), True, True, False),
    # shoulder turned to +-y, upper arm out to |y| = 0.425 > 0.35 (clear of the box), forearm
    # straight down outside the footprint to z = -0.10 m: the floor only
    ((PI / 2, 0, PI / 2, 0, 0, 0), True, False, False),
    # upper arm 30 deg up, forearm folded down into the box: wrist at (-0.37, 0, 0.11)
    ((0, -PI / 6, 2 * PI / 3, 0, 0, 0), False, True, False),
    # forearm folded back onto the upper arm (pointing up)
    ((0, -PI / 2, 0.999 * PI, 0, 0, 0), False, False, True),
    # straight up: free (tool at z = 1.1 m)
    ((0, -PI / 2, 0, 0, 0, 0), False, False, False),
    # upper arm up, forearm horizontal at z = 0.71 m: free
    ((0, -PI / 2, PI / 2, 0, 0, 0), False, False, False),
]


def test_the_kinematics_are_the_d_h_product(paper):
    q = np.array([h[0] for h in HAND])
    pts = arm_points(paper, q)
    for k in range(len(q)):
        np.testing.assert_allclose(pts[k], _chain(paper, q[k]), atol=1e-12)


@pytest.mark.parametrize("pose, floor, platform, self_hit", HAND)
def test_hand_placed_poses(paper, pose, floor, platform, self_hit):
    res = check_poses(paper, [pose])
    assert bool(res.below_floor[0]) is floor
    assert bool(res.in_platform[0]) is platform
    assert bool(res.self_collision[0]) is self_hit
    assert bool(res.feasible[0]) is not (floor or platform or self_hit)


def test_the_down_pose_clearance_is_the_hand_figure(paper):
    """Straight down: the lowest point is the wrist-to-tool segment at z = 0.289 - 0.425 -
    0.392 = -0.528 m, so the floor clearance is -0.528 - r."""
    res = check_poses(paper, [(0, PI / 2, 0, 0, 0, 0)])
    assert res.floor_clearance[0] == pytest.approx(0.289 - 0.425 - 0.39225 - LINK_RADIUS, abs=2e-3)
    assert not res.out_of_range[0]
    assert check_poses(paper, [(4.0, 0, 0, 0, 0, 0)]).out_of_range[0]  # range +-pi


def _brute(spec, q, r):
    """Clearances by dense sampling of the capsule axes (upper bounds of the true ones)."""
    pts = _chain(spec, q)
    t = np.linspace(0.0, 1.0, 801)[:, None]
    segs = [pts[i] + t * (pts[i + 1] - pts[i]) for i in range(len(pts) - 1)]
    floor = min(s[:, 2].min() for s in segs) - r
    half = 0.5 * np.array(spec.platform.size)
    lo = np.array([-half[0], -half[1], spec.platform.height - half[2]])
    hi = np.array([half[0], half[1], spec.platform.height + spec.platform.mount_xyz[2]])
    box = min(
        np.linalg.norm(np.maximum(np.maximum(lo - s, s - hi), 0), axis=1).min() for s in segs[1:]
    )  # segment 0 is the mount column, fixed to the platform
    lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    self_c = np.inf
    for i in range(len(segs)):
        for j in range(i + 2, len(segs)):
            if lengths[i + 1 : j].sum() > 2 * r:
                d = np.linalg.norm(segs[i][::4, None] - segs[j][None, ::4], axis=2).min()
                self_c = min(self_c, d - 2 * r)
    return floor, box - r, self_c


@pytest.mark.slow
def test_random_poses_agree_with_a_brute_force(paper):
    rng = np.random.default_rng(3)
    q = rng.uniform(-PI, PI, size=(60, 6))
    res = check_poses(paper, q)
    for k in range(len(q)):
        floor, box, self_c = _brute(paper, q[k], LINK_RADIUS)
        assert res.floor_clearance[k] == pytest.approx(floor, abs=1e-12)
        # the exact distance is below the sampled one, by at most the sample spacing
        assert -2e-3 <= res.platform_clearance[k] - box <= 1e-9, k
        assert -4e-3 <= res.self_clearance[k] - self_c <= 1e-9, k
    assert 5 < res.feasible.sum() < 55  # both kinds present


def test_design_proposes_only_poses_the_robot_can_take(paper, capsys):
    """The README's command: every proposed pose is free by the independent brute force."""
    assert main(["identify", "paper", "--design", "8", "--candidates", "300", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["candidates"] == 300 and doc["feasibility"]["drawn"] > 300
    for q in doc["poses"]:
        floor, box, self_c = _brute(paper, q, LINK_RADIUS)
        assert min(floor, box, self_c) > 0, (q, floor, box, self_c)


@pytest.mark.slow
def test_sweep_samples_feasible_keeps_only_free_poses(paper, tmp_path, capsys):
    """``sweep --samples N --feasible``: every row is free by the brute force; without the flag
    the same draw holds poses through the floor (the premise); a grid is refused."""
    import pandas as pd

    cols = list(paper.joint_names)
    for flag, out in (([], tmp_path / "all"), (["--feasible"], tmp_path / "free")):
        argv = ["sweep", "paper", "--samples", "30", "--fields", "f", "--out", str(out)]
        assert main([*argv, *flag, "--quiet"]) == 0
    table_all = pd.read_parquet(tmp_path / "all")
    table = pd.read_parquet(tmp_path / "free")
    assert len(table) == 30
    clear = [min(_brute(paper, q, LINK_RADIUS)) for q in table[cols].to_numpy()]
    assert min(clear) > 0, clear
    assert min(min(_brute(paper, q, LINK_RADIUS)) for q in table_all[cols].to_numpy()) < 0
    argv = ["sweep", "paper", "--grid", "theta2=4", "--feasible", "--out", str(tmp_path / "g")]
    assert main(argv) == 2
    assert "--feasible" in capsys.readouterr().err
