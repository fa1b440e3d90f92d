"""Generated URDFs: committed files in sync, loadable by Pinocchio and yourdfpy, frames right."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from platvib.model.spec import load_model
from platvib.model.urdf import generate_urdf

ROOT = Path(__file__).resolve().parent.parent
URDF_DIR = ROOT / "models" / "urdf"


@pytest.mark.slow
def test_committed_urdfs_are_up_to_date():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "generate_urdf.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr


def test_check_notices_a_stale_file(tmp_path, monkeypatch):
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import generate_urdf as gen
    finally:
        sys.path.pop(0)
    monkeypatch.setattr(gen, "OUT", tmp_path)
    assert gen.main([]) == 0  # writes into tmp_path
    assert gen.main(["--check"]) == 0
    victim = sorted(tmp_path.glob("*.urdf"))[0]
    victim.write_text(victim.read_text().replace("0.2", "0.25", 1))
    assert gen.main(["--check"]) == 1
    (tmp_path / "stray.urdf").write_text("<robot/>")
    assert gen.main([]) == 0 and not (tmp_path / "stray.urdf").exists()
    assert gen.main(["--check"]) == 0


def dh(theta, d, a, alpha):
    """Independent D-H transform, written out from the seed paper's matrix."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1.0],
        ]
    )


@pytest.mark.parametrize("rigid", [True, False])
@pytest.mark.slow
def test_pinocchio_and_yourdfpy_load_the_files(rigid):
    import pinocchio as pin
    import yourdfpy

    spec = load_model("paper")
    if rigid:
        spec = spec.rigid()
    path = URDF_DIR / f"paper_{spec.variant}.urdf"
    model = pin.buildModelFromUrdf(str(path))
    assert tuple(model.names[1:]) == spec.dof_names()
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    assert set(robot.actuated_joint_names) == set(spec.dof_names())

    rng = np.random.default_rng(7)
    data = model.createData()
    tool = model.getFrameId("tool")
    for _ in range(20):
        q_arm = rng.uniform(-np.pi, np.pi, len(spec.links))
        z = rng.uniform(-0.05, 0.05, len(spec.platform_dof_names()))
        q = np.concatenate([z, q_arm])
        # independent chain: I-U (d = z_u), U-S (d = 0.2 + z_s), then S-1 ... 5-6
        t = np.eye(4)
        if not rigid:
            t = t @ dh(0, z[0], 0, 0)
        t = t @ dh(0, spec.platform.height + z[-1], 0, 0)
        for link, qi in zip(spec.links, q_arm):
            t = t @ dh(link.theta + qi, link.d, link.a, link.alpha)
        pin.framesForwardKinematics(model, data, q)
        assert np.allclose(data.oMf[tool].homogeneous, t, atol=1e-12)
        cfg = dict(zip(spec.dof_names(), q))
        robot.update_cfg(cfg)
        assert np.allclose(robot.get_transform("tool", "world"), t, atol=1e-12)


def test_generation_is_deterministic():
    spec = load_model("paper")
    assert generate_urdf(spec) == generate_urdf(load_model("paper"))
    assert "do not edit by hand" in generate_urdf(spec)


@pytest.mark.parametrize("name", ["a --> b", "x--y-", '<!-- & "q" \' >', "é模型 -->"])
def test_model_names_that_end_xml_comments_give_a_valid_urdf(name):
    import dataclasses
    import xml.etree.ElementTree as ET

    import pinocchio as pin

    spec = dataclasses.replace(load_model("paper"), name=name)
    text = generate_urdf(spec)
    comment = text.splitlines()[1]
    assert comment.startswith("<!--") and comment.endswith("-->")
    assert "--" not in comment[4:-3]
    assert ET.fromstring(text.split("\n", 2)[2]).get("name") == f"{name}_isolated"
    model = pin.buildModelFromXML(text)
    assert tuple(model.names[1:]) == spec.dof_names()
