"""Arms from their URDF (platvib.model.arm): closed form, then every shipped arm against Pinocchio
on its file alone, the UR5 from its URDF against the D-H UR5, and a battery of hostile files.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from platvib import cli
from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes
from platvib.errors import SpecError
from platvib.model.arm import (
    SHIPPED_ARMS,
    ArmDataWarning,
    build_arm,
    load_arm,
    mount,
    parse_urdf,
    robot_urdf_path,
    suspicious_data,
)
from platvib.model.multibody import build
from platvib.model.spec import Link, Platform, load_model

pin = pytest.importorskip("pinocchio")

ARMS = list(SHIPPED_ARMS)


def _quiet_load(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmDataWarning)
        return load_model(name)


# --------------------------------------------------------------------------- closed form

PENDULUM = """<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <joint name="hinge" type="revolute">
    <parent link="base"/><child link="bob"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="1"/>
  </joint>
  <link name="bob">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="tip_fixed" type="fixed">
    <parent link="bob"/><child link="tip"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
</robot>
"""


def _model_file(tmp_path: Path, arm_lines: str, *, isolator: bool = False) -> Path:
    iso = (
        "[isolator]\nunsprung_mass = 40.0\nunsprung_inertia = [1.0, 1.0, 1.0]\n"
        "stiffness = 1.5e5\ndamping_ratio = 0.2\n"
        if isolator
        else ""
    )
    text = (
        'name = "t"\ngravity = 0.0\n[platform]\nmass = 100.0\ninertia = [10.0, 10.0, 10.0]\n'
        f"height = 0.2\n{iso}[arm]\n{arm_lines}\n"
    )
    path = tmp_path / "model.toml"
    path.write_text(text)
    return path


def test_pendulum_closed_form(tmp_path):
    """A hinge about y carrying a bob and a fixed tip: M = I_yy + m r^2 summed (fixed merged)."""
    (tmp_path / "pendulum.urdf").write_text(PENDULUM)
    path = _model_file(tmp_path, 'urdf = "pendulum.urdf"\nstiffness = 100.0\ndamping = 0.0')
    spec = load_model(path)
    assert spec.joint_names == ("hinge",) and spec.links == ()
    assert spec.joint_range("hinge") == (-1.5, 1.5)
    lin = linearize(spec, [0.3])
    inertia = 0.02 + 2.0 * 0.4**2 + 0.001 + 0.5 * 0.8**2
    assert lin.M[0, 0] == pytest.approx(inertia, rel=1e-14)
    res = modes(lin)
    assert res.natural_frequencies_hz[0] == pytest.approx(
        math.sqrt(100.0 / inertia) / (2 * math.pi), rel=1e-12
    )
    # the tool is the tip of the chain: 0.8 m along the bob, 0.5 m + height above ground
    expected = np.array([0.8 * math.cos(0.3), 0.0, 0.2 + 0.5 - 0.8 * math.sin(0.3)])
    assert np.allclose(lin.tool_position, expected, atol=1e-14)


def test_pendulum_tip_link_and_base_link(tmp_path):
    tree = parse_urdf(PENDULUM, source="p.urdf")
    arm = build_arm(tree, tip_link="bob")
    assert arm.tip_link == "bob" and arm.joint_names == ("hinge",)
    with pytest.raises(SpecError, match="no moving joint"):
        build_arm(tree, base_link="bob")
    with pytest.raises(SpecError, match="no link 'nope'"):
        build_arm(tree, tip_link="nope")


# --------------------------------------------------------------------------- every shipped arm


def _file_model(arm):
    """Pinocchio on the arm's URDF alone (fixed base), joints off the chain locked."""
    full = pin.buildModelFromUrdf(str(robot_urdf_path(arm.robot)))
    q_lock = pin.neutral(full)
    locked = dict(arm.locked)
    lock_ids = []
    for jid in range(1, full.njoints):
        name = full.names[jid]
        if name not in arm.joint_names:
            lock_ids.append(jid)
            q_lock[full.joints[jid].idx_q] = locked[name]
    return pin.buildReducedModel(full, lock_ids, q_lock) if lock_ids else full


def _file_q(model, q_arm):
    q = []
    for jid in range(1, model.njoints):
        angle = q_arm[jid - 1]
        q += [math.cos(angle), math.sin(angle)] if model.joints[jid].nq == 2 else [angle]
    return np.array(q)


@pytest.mark.parametrize("robot", ARMS)
def test_arm_block_equals_urdf_mass_matrix(robot):
    """M(q) of the mounted arm (rocked mount, isolator) = M(q) of the URDF alone, 1e-12."""
    spec = _quiet_load(robot)
    spec = dataclasses.replace(
        spec,
        platform=dataclasses.replace(
            spec.platform, mount_xyz=(0.1, -0.2, 0.15), mount_rpy=(0.3, -0.2, 2.0)
        ),
    )
    arm = spec.arm
    file_model = _file_model(arm)
    assert tuple(file_model.names[1:]) == spec.joint_names
    data = file_model.createData()
    rb = build(spec)
    n = len(spec.joints)
    rng = np.random.default_rng(sum(map(ord, robot)))
    worst = 0.0
    for _ in range(20):
        q_arm = np.array([rng.uniform(*spec.joint_range(name)) for name in spec.joint_names])
        m_file = np.array(pin.crba(file_model, data, _file_q(file_model, q_arm)))
        m_file = np.triu(m_file) + np.triu(m_file, 1).T
        m_arm = rb.mass_matrix(rb.q_full(q_arm))[-n:, -n:]
        worst = max(worst, np.abs(m_arm - m_file).max() / max(1.0, np.abs(m_file).max()))
    assert worst <= 1e-12, f"{robot}: largest error {worst:.3g} (relative to max |M|, >= 1)"


@pytest.mark.parametrize("robot", ARMS)
def test_tool_is_the_tip_link(robot):
    spec = _quiet_load(robot).rigid()
    arm = spec.arm
    file_model = _file_model(arm)
    data = file_model.createData()
    rb = build(spec)
    q_arm = np.array(spec.configuration())
    pin.framesForwardKinematics(file_model, data, _file_q(file_model, q_arm))
    tip = data.oMf[file_model.getFrameId(arm.tip_link, pin.FrameType.BODY)].translation
    expected = np.array(tip) + np.array([0.0, 0.0, spec.platform.height])
    assert np.abs(rb.tool_position(rb.q_full(q_arm)) - expected).max() < 1e-12


def test_shipped_arms_resolve_and_lock_grippers():
    for robot in ARMS:
        arm = _quiet_load(robot).arm
        assert arm.robot == robot
        assert all(j.stiffness > 0 and j.damping_ratio == 0.1 for j in arm.joints)
    assert "ur3_robot.urdf" in str(robot_urdf_path("ur3"))  # not the UR5 (upstream maps it so)
    panda = _quiet_load("panda").arm
    assert dict(panda.locked) == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    assert len(panda.joints) == 7
    assert len(_quiet_load("kinova").arm.joints) == 6  # 3 continuous joints, one angle each
    # stiffness from the effort limit: 100 N m/rad per N m
    ur5 = _quiet_load("ur5").arm
    assert [j.stiffness for j in ur5.joints] == [15000.0] * 3 + [2800.0] * 3


# --------------------------------------------------------------------------- UR5: URDF vs D-H

UR5_D = (0.089159, 0.0, 0.0, 0.13585 - 0.1197 + 0.093, 0.09465, 0.0823)
UR5_A = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
UR5_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
RZ_PI = np.diag([-1.0, -1.0, 1.0, 1.0])  # the UR5 URDF base frame in the D-H base frame


def _dh_frames(q):
    from platvib.model.dh import dh_transform

    frames = [np.eye(4)]
    for qi, d, a, alpha in zip(q, UR5_D, UR5_A, UR5_ALPHA):
        frames.append(frames[-1] @ dh_transform(qi, d, a, alpha))
    return frames[1:]


def _ur5_dh_spec(urdf_spec):
    """The D-H UR5 with the URDF's inertials re-expressed in the D-H frames.

    Same stiffness and damping; the URDF's base link (4 kg at the arm's base, on the
    platform) is added to the D-H platform, and the D-H arm frame 0 is the URDF base rotated
    back by pi about z.
    """
    file_model = pin.buildModelFromUrdf(str(robot_urdf_path("ur5")))
    data = file_model.createData()
    rng = np.random.default_rng(3)
    x = None
    for q in [np.zeros(6)] + list(rng.uniform(-3, 3, size=(10, 6))):
        pin.forwardKinematics(file_model, data, q)
        xq = [
            np.linalg.inv(d) @ RZ_PI @ data.oMi[j].homogeneous
            for j, d in zip(range(1, 7), _dh_frames(q))
        ]
        if x is None:
            x = xq
        # the URDF writes pi/2 as 1.57079632679: its frames are the D-H frames to 1e-11
        assert max(np.abs(a - b).max() for a, b in zip(x, xq)) < 1e-10
    links = []
    for j, joint in enumerate(urdf_spec.joints):
        inertia = file_model.inertias[j + 1]
        rot, trans = x[j][:3, :3], x[j][:3, 3]
        com = rot @ np.array(inertia.lever) + trans
        t = rot @ np.array(inertia.inertia) @ rot.T
        links.append(
            Link(
                name=f"theta{j + 1}",
                joint="revolute",
                theta=0.0,
                d=UR5_D[j],
                a=UR5_A[j],
                alpha=UR5_ALPHA[j],
                mass=float(inertia.mass),
                com=tuple(com),
                inertia=(t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]),
                stiffness=joint.stiffness,
                damping=joint.damping,
                damping_ratio=joint.damping_ratio,
            )
        )
    base = urdf_spec.arm.links[[lk.name for lk in urdf_spec.arm.links].index("base_link")]
    assert base.com_xyz == (0.0, 0.0, 0.0) and base.inertia[0] == base.inertia[1]
    plat = urdf_spec.platform
    inertia = tuple(a + b for a, b in zip(plat.inertia, base.inertia))  # Rz(pi) keeps it
    platform = dataclasses.replace(
        plat, mass=plat.mass + base.mass, inertia=inertia, mount_rpy=(0.0, 0.0, 0.0)
    )
    return dataclasses.replace(
        urdf_spec,
        links=tuple(links),
        arm=None,
        platform=platform,
    )


def test_ur5_urdf_and_dh_give_the_same_frequencies():
    urdf_spec = _quiet_load("ur5")
    urdf_spec = dataclasses.replace(
        urdf_spec, platform=dataclasses.replace(urdf_spec.platform, mount_rpy=(0.0, 0.0, math.pi))
    )
    dh_spec = _ur5_dh_spec(urdf_spec)
    rng = np.random.default_rng(8)
    for q in [urdf_spec.configuration()] + list(rng.uniform(-3, 3, size=(3, 6))):
        for variant in ("rigid", "isolated"):
            pair = [s.rigid() if variant == "rigid" else s for s in (urdf_spec, dh_spec)]
            res = [modes(linearize(s, q)) for s in pair]
            for key in ("natural_frequencies_hz", "damped_frequencies_hz", "damping_ratios"):
                a, b = (np.asarray(getattr(r, key)) for r in res)
                err = np.abs(a - b).max() / np.abs(b).max()
                assert err < 1e-9, f"{variant} {key} differ by {err:.3g} at q={q}"


# --------------------------------------------------------------------------- warnings


def test_ur5_wrist_inertia_is_flagged():
    arm = load_arm(robot="ur5", warn=False)
    flagged = {w.split("'")[1] for w in arm.warnings if "inertia implausible" in w}
    assert flagged == {"wrist_1_link", "wrist_2_link", "wrist_3_link"}
    with pytest.warns(ArmDataWarning, match="wrist_1_link"):
        load_arm(robot="ur5")


def test_plausible_links_give_no_warning_and_far_com_does():
    assert suspicious_data(parse_urdf(PENDULUM)) == []
    far = PENDULUM.replace('<origin xyz="0.4 0 0" rpy="0 0 0"/>', '<origin xyz="5 0 0"/>')
    found = suspicious_data(parse_urdf(far))
    assert len(found) == 1 and "centre of mass 4.2 m away" in found[0]
    big = PENDULUM.replace('iyy="0.02" izz="0.02"', 'iyy="2.0" izz="2.0"')
    found = suspicious_data(parse_urdf(big))
    assert len(found) == 1 and "link 'bob': inertia implausible" in found[0]


def test_cli_prints_warnings_on_stderr(capsys, tmp_path):
    assert cli.main(["analyze", "--arm", "ur5,so101", "--out", str(tmp_path)]) == 0
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    # the table (title, header, rule, one row per arm), then the files it wrote
    assert len(lines) == 7 and lines[3].startswith("ur5 ") and lines[4].startswith("so101 ")
    assert lines[5:] == [f"wrote {tmp_path / 'arms.json'}", f"wrote {tmp_path / 'arms.csv'}"]
    assert (tmp_path / "arms.json").is_file() and (tmp_path / "arms.csv").is_file()
    assert err.count("warning: ur5: link 'wrist_") == 3


def test_cli_compares_all_shipped_arms(capsys, tmp_path):
    import json

    assert cli.main(["analyze", "--arm", "all", "--json", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [r["arm"] for r in doc["arms"]] == ARMS
    for r in doc["arms"]:
        # the isolator (3.8 Hz) comes first; the arm's own modes are higher
        assert 3.0 < r["isolated"]["f1_hz"] < r["rigid"]["f1_hz"]
        assert r["isolated"]["peak_ee_z"] > 1.0


# --------------------------------------------------------------------------- model files


def test_arm_table_errors(tmp_path):
    (tmp_path / "p.urdf").write_text(PENDULUM)
    cases = [
        (
            'urdf = "p.urdf"\nstiffness = { hinge = 1.0, elbow = 2.0 }\ndamping = 0.0',
            "unknown joint 'elbow'",
        ),
        ('urdf = "p.urdf"\ndamping = 0.0', "no stiffness for joint 'hinge'"),
        ('urdf = "p.urdf"\nstiffness = 1.0', "no damping or damping_ratio"),
        ('urdf = "p.urdf"\nstiffness = 1.0\ndamping = 1.0\ndamping_ratio = 0.1', "both damping"),
        ('urdf = "p.urdf"\nstiffness = 0.0\ndamping = 1.0', "stiffness"),
        ('urdf = "p.urdf"\nrobot = "ur5"\nstiffness = 1.0\ndamping = 1.0', "one of them"),
        ('urdf = "missing.urdf"\nstiffness = 1.0\ndamping = 1.0', "no such file"),
        ('robot = "no_such_robot"\nstiffness = 1.0\ndamping = 1.0', "no robot 'no_such_robot'"),
        ('urdf = "p.urdf"\nstifness = 1.0', "arm.stifness: unknown key"),
        ('urdf = "p.urdf"\ntip_link = "nope"\nstiffness = 1.0\ndamping = 1.0', "no link 'nope'"),
    ]
    for lines, message in cases:
        path = _model_file(tmp_path, lines)
        with pytest.raises(SpecError, match=message) as info:
            load_model(path)
        assert str(path) in str(info.value) or "p.urdf" in str(info.value)
    path = _model_file(tmp_path, 'urdf = "p.urdf"\nstiffness = 1.0\ndamping = 1.0')
    path.write_text(path.read_text() + "[[links]]\nmass = 1.0\n")
    with pytest.raises(SpecError, match="not both"):
        load_model(path)


def test_arm_table_per_joint_values(tmp_path):
    urdf = PENDULUM.replace("</robot>", "") + (
        '<joint name="j2" type="continuous"><parent link="tip"/><child link="c"/>'
        '<axis xyz="0 0 2"/></joint>'
        '<link name="c"><inertial><mass value="1"/>'
        '<inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        "</robot>"
    )
    (tmp_path / "two.urdf").write_text(urdf)
    path = _model_file(
        tmp_path,
        f'urdf = "{tmp_path / "two.urdf"}"\nstiffness = {{ "*" = 50.0, j2 = 70.0 }}\n'
        "damping_ratio = { hinge = 0.2 }\ndamping = { j2 = 1.5 }",
    )
    path.write_text(path.read_text() + "[configurations]\ndefault = [0.1, 0.2]\n")
    spec = load_model(path)
    hinge, j2 = spec.joints
    assert (hinge.stiffness, hinge.damping_ratio, hinge.damping) == (50.0, 0.2, None)
    assert (j2.stiffness, j2.damping, j2.damping_ratio, j2.range) == (70.0, 1.5, None, None)
    assert spec.joint_range("j2") == (-math.pi, math.pi)
    assert spec.configuration() == (0.1, 0.2)
    assert spec.arm.urdf_joints[-1].axis == (0.0, 0.0, 1.0)  # normalised
    assert linearize(spec).C[1, 1] == 1.5


def test_mimic_on_the_chain_is_refused_off_the_chain_locked():
    text = PENDULUM.replace(
        '<limit lower="-1.5"', '<mimic joint="other"/>\n    <limit lower="-1.5"'
    ).replace(
        "</robot>",
        '<joint name="other" type="revolute"><parent link="base"/><child link="x"/>'
        '<limit lower="0.2" upper="1" effort="1" velocity="1"/></joint>'
        f'<link name="x">{_IN}</link></robot>',
    )
    tree = parse_urdf(text, source="m.urdf")
    with pytest.raises(SpecError, match="joint 'hinge': mimics joint 'other'"):
        build_arm(tree, tip_link="tip")
    arm = build_arm(tree, tip_link="x")  # the hinge is now off the chain: locked at 0
    assert arm.joint_names == ("other",)
    assert dict(arm.locked) == {"hinge": 0.0}


def test_missing_example_robot_data_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "example_robot_data", None)
    with pytest.raises(SpecError, match="pip install example-robot-data"):
        robot_urdf_path("ur5")


def test_default_tip_needs_tip_link_at_a_two_finger_gripper():
    tree = parse_urdf(robot_urdf_path("panda").read_bytes(), source="panda.urdf")
    with pytest.raises(SpecError, match="branches at link 'panda_hand'.*give arm.tip_link"):
        build_arm(tree)
    assert build_arm(tree, tip_link="panda_hand_tcp").tip_link == "panda_hand_tcp"


# --------------------------------------------------------------------------- hostile files


def _robot(body: str) -> str:
    return f'<?xml version="1.0"?>\n<robot name="h">{body}</robot>\n'


_IN = (
    '<inertial><mass value="1"/>'
    '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>'
)
_LIM = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'


def _arm(link_b: str = f'<link name="b">{_IN}</link>', joint: str = "") -> str:
    joint = joint or (
        f'<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
        f'<axis xyz="0 0 1"/>{_LIM}</joint>'
    )
    return _robot(f'<link name="a"/>{joint}{link_b}')


def _with_inertial(mass: str = "1", ixx="0.1", iyy="0.1", izz="0.1", xyz="0 0 0") -> str:
    return _arm(
        f'<link name="b"><inertial><origin xyz="{xyz}"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/>'
        "</inertial></link>"
    )


def _joint(axis="0 0 1", xyz="0 0 0", jtype="revolute", limit=_LIM, extra="") -> str:
    return _arm(
        joint=f'<joint name="j" type="{jtype}"><parent link="a"/><child link="b"/>'
        f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>{limit}{extra}</joint>'
    )


def _long_chain(n: int) -> str:
    parts = ['<link name="l0"/>']
    for i in range(1, n + 1):
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<axis xyz="0 0 1"/>{_LIM}</joint><link name="l{i}">{_IN}</link>'
        )
    return _robot("".join(parts))


LAUGHS = (
    '<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol">'
    + "".join(f'<!ENTITY lol{i} "{("&lol" + str(i - 1) + ";") * 10}">' for i in range(1, 10))
    + ']>\n<robot name="&lol9;"><link name="a"/></robot>'
).replace("&lol0;", "&lol;")

HOSTILE = {
    "malformed_unclosed": ('<robot name="r"><link name="a"></robot>', "malformed XML"),
    "empty_file": ("", "malformed XML"),
    "not_xml": ("hello, robot", "malformed XML"),
    "non_utf8": (b'<robot name="\xff\xfe"><link name="a"/></robot>', "malformed XML"),
    "billion_laughs": (LAUGHS, "DOCTYPE declaration refused"),
    "external_entity": (
        '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        '<robot name="&x;"><link name="a"/></robot>',
        "DOCTYPE declaration refused",
    ),
    "external_dtd": (
        '<?xml version="1.0"?><!DOCTYPE robot SYSTEM "http://example.com/robot.dtd">'
        '<robot name="r"><link name="a"/></robot>',
        "DOCTYPE declaration refused",
    ),
    "parameter_entity": (
        '<!DOCTYPE r [<!ENTITY % p SYSTEM "http://example.com/p.dtd"> %p;]><robot/>',
        "DOCTYPE declaration refused",
    ),
    "undefined_entity": ('<robot name="&x;"><link name="a"/></robot>', "malformed XML"),
    "wrong_root": ('<sdf version="1.6"><model name="m"/></sdf>', "not <robot>"),
    "no_links": ("<robot name='r'/>", "no <link>"),
    "missing_parent": (
        _robot(
            f'<link name="b">{_IN}</link><joint name="j" type="revolute"><parent link="ghost"/>'
            f'<child link="b"/>{_LIM}</joint>'
        ),
        "parent link 'ghost' does not exist",
    ),
    "two_roots": (_robot('<link name="a"/><link name="c"/>'), "2 root links"),
    "loop": (
        _robot(
            '<link name="r"/><link name="a"/><link name="b"/>'
            '<joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>'
            '<joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint>'
        ),
        "loop through links 'a', 'b'",
    ),
    "loop_without_root": (
        _robot(
            '<link name="a"/><link name="b"/>'
            '<joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>'
            '<joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint>'
        ),
        "no root link",
    ),
    "two_parents": (
        _robot(
            '<link name="a"/><link name="c"/><link name="b"/>'
            '<joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>'
            '<joint name="j2" type="fixed"><parent link="c"/><child link="b"/></joint>'
        ),
        "two parent joints",
    ),
    "self_joint": (
        _robot(
            '<link name="a"/><joint name="j" type="fixed">'
            '<parent link="a"/><child link="a"/></joint>'
        ),
        "to itself",
    ),
    "nan_mass": (_with_inertial(mass="nan"), "not a plain decimal number"),
    "nan_origin": (_joint(xyz="0 nan 0"), "joint 'j' origin xyz: 'nan' is not a plain"),
    "inf_inertia": (_with_inertial(ixx="inf"), "inertia ixx: 'inf' is not a plain"),
    "unit_mass": (_with_inertial(mass="2kg"), "'2kg' is not a plain decimal number"),
    "unit_length": (_joint(xyz="0.1m 0 0"), "'0.1m' is not a plain"),
    "underscore_number": (_with_inertial(mass="1_000"), "'1_000' is not a plain"),
    "hex_number": (_with_inertial(mass="0x1p3"), "'0x1p3' is not a plain"),
    "overflow_number": (_with_inertial(mass="1e999"), "is not finite"),
    "negative_mass": (_with_inertial(mass="-1"), "mass must be >= 0"),
    "zero_mass_moving": (_with_inertial(mass="0", ixx="0", iyy="0", izz="0"), "has zero mass"),
    "zero_mass_with_inertia": (_with_inertial(mass="0"), "zero mass with a nonzero inertia"),
    "no_inertial_moving": (_arm(link_b='<link name="b"/>'), "which has no <inertial>"),
    "inertial_without_mass": (
        _arm(
            link_b='<link name="b"><inertial>'
            '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        ),
        "without <mass>",
    ),
    "triangle_inequality": (_with_inertial(ixx="0.1", iyy="0.1", izz="0.3"), "triangle inequality"),
    "negative_inertia": (_with_inertial(ixx="-0.1"), "not positive definite"),
    "huge_mass": (_with_inertial(mass="1e300"), "at most"),
    "far_origin": (_joint(xyz="1e300 0 0"), "more than 1000 m away"),
    "zero_axis": (_joint(axis="0 0 0"), "joint 'j' axis: zero axis"),
    "short_axis": (_joint(axis="0 1"), "needs 3 numbers"),
    "floating_joint": (_joint(jtype="floating"), "'floating' is not supported"),
    "revolute_without_limit": (_joint(limit=""), "needs a <limit>"),
    "inverted_limit": (
        _joint(limit='<limit lower="1" upper="-1" effort="1" velocity="1"/>'),
        "must be below upper",
    ),
    "mimic_on_chain": (_joint(extra='<mimic joint="j"/>'), "mimic joints on the arm's chain"),
    "reserved_joint_name": (_joint().replace('name="j"', 'name="z_s"'), "not one of"),
    "quote_in_name": (_robot("<link name='a\"b'/>"), "not a usable name"),
    "duplicate_link": (_robot('<link name="a"/><link name="a"/>'), "link name used twice"),
    "only_fixed_joints": (
        _robot(
            '<link name="a"/><joint name="f" type="fixed"><parent link="a"/>'
            '<child link="b"/></joint><link name="b"/>'
        ),
        "no moving joint",
    ),
    "sweep_column_joint_name": (
        _joint().replace('name="j"', 'name="peak_ee_z"'),
        "column of sweep tables",
    ),
    "mode_column_joint_name": (_joint().replace('name="j"', 'name="f3_hz"'), "column of sweep"),
    "unknown_encoding": (
        b'<?xml version="1.0" encoding="foo"?><robot name="r"><link name="a"/></robot>',
        "unusable XML encoding",
    ),
    "codec_not_text": (
        b'<?xml version="1.0" encoding="rot13"?><robot name="r"><link name="a"/></robot>',
        "unusable XML encoding",
    ),
    "point_mass_on_the_axis": (
        _with_inertial(mass="2", ixx="0", iyy="0", izz="0", xyz="0 0 0.1"),
        "turns no inertia about its axis",
    ),
    "deep_nesting": ("<robot>" + "<x>" * 100 + "</x>" * 100 + "</robot>", "nested deeper"),
    "links_5000": (
        _robot("".join(f'<link name="l{i}"/>' for i in range(5000))),
        "5000 links exceed the cap",
    ),
    "chain_too_long": (_long_chain(80), "80 moving joints, more than the cap of 64"),
    "attribute_10MB": (
        _robot(
            '<link name="a"><visual><geometry><mesh filename="'
            + "x" * 10_000_000
            + '"/></geometry></visual></link>'
        ),
        "characters long",
    ),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_urdf_is_a_clear_error(case, tmp_path):
    text, message = HOSTILE[case]
    path = tmp_path / f"{case}.urdf"
    path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    with pytest.raises(SpecError) as info:
        load_arm(urdf=path, warn=False)
    assert message in str(info.value), str(info.value)[:300]
    assert len(str(info.value)) < 600 and "\n" not in str(info.value)


def test_hostile_battery_size():
    assert len(HOSTILE) >= 30


def test_hostile_urdf_cli_exit_2_one_line(tmp_path, capsys):
    for case in (
        "billion_laughs",
        "missing_parent",
        "triangle_inequality",
        "links_5000",
        "nan_mass",
    ):
        text, message = HOSTILE[case]
        (tmp_path / "arm.urdf").write_text(text)
        model = _model_file(tmp_path, 'urdf = "arm.urdf"\nstiffness = 1.0\ndamping = 1.0')
        assert cli.main(["modes", str(model)]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1 and message in err, err


def test_hostile_urdf_cli_subprocess(tmp_path):
    (tmp_path / "arm.urdf").write_text(HOSTILE["external_entity"][0])
    model = _model_file(tmp_path, 'urdf = "arm.urdf"\nstiffness = 1.0\ndamping = 1.0')
    proc = subprocess.run(
        [sys.executable, "-m", "platvib", "modes", str(model)], capture_output=True, text=True
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "DOCTYPE declaration refused" in proc.stderr


def test_huge_file_is_refused_before_parsing():
    with pytest.raises(SpecError, match="bytes"):
        parse_urdf(b" " * (16 * 1024 * 1024 + 1))


def test_meshes_are_never_read(tmp_path, monkeypatch):
    """A mesh path pointing at a missing file does not matter: geometry is not loaded."""
    text = PENDULUM.replace(
        '<link name="bob">',
        '<link name="bob"><visual><geometry>'
        '<mesh filename="/nonexistent/evil.stl"/></geometry></visual>',
    )
    opened = []
    real_open = Path.open

    def spy(self, *args, **kwargs):
        opened.append(str(self))
        return real_open(self, *args, **kwargs)

    path = tmp_path / "p.urdf"
    path.write_text(text)
    monkeypatch.setattr(Path, "open", spy)
    arm = load_arm(urdf=path, warn=False)
    assert arm.joint_names == ("hinge",) and opened == [str(path)]


def test_arm_on_a_rocking_platform():
    """heave-pitch-roll platform on four mounts: the arm block is still the URDF's M(q)."""
    import tomllib

    from platvib.model.spec import BUILTIN_DIR, parse_model

    doc = tomllib.loads((BUILTIN_DIR / "panda.toml").read_text())
    corners = [(sx * 0.4, sy * 0.3) for sx in (1, -1) for sy in (1, -1)]
    doc["platform"].update(
        motion="heave-pitch-roll", wheels=[{"xyz": [x, y, -0.2]} for x, y in corners]
    )
    for key in ("stiffness", "damping_ratio"):
        doc["isolator"].pop(key)
    doc["isolator"]["mounts"] = [
        {"xyz": [x, y, 0.0], "stiffness": 3.75e4, "damping_ratio": 0.2} for x, y in corners
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmDataWarning)
        spec = parse_model(doc, source="rocking")
    assert spec.dof_names()[:6] == ("z_u", "pitch_u", "roll_u", "z_s", "pitch_s", "roll_s")
    file_model = _file_model(spec.arm)
    rb = build(spec)
    q_arm = np.array(spec.configuration())
    m_file = np.array(pin.crba(file_model, file_model.createData(), _file_q(file_model, q_arm)))
    m_file = np.triu(m_file) + np.triu(m_file, 1).T
    m_arm = rb.mass_matrix(rb.q_full(q_arm))[6:, 6:]
    assert np.abs(m_arm - m_file).max() <= 1e-12 * np.abs(m_file).max()
    res = modes(linearize(spec))
    assert res.natural_frequencies_hz.shape == (len(spec.free_dof_names()),)


def test_analyze_arm_refuses_a_bare_urdf(tmp_path, capsys):
    (tmp_path / "p.urdf").write_text(PENDULUM)
    assert cli.main(["analyze", "--arm", str(tmp_path / "p.urdf")]) == 2
    assert "not the URDF itself" in capsys.readouterr().err


def test_platform_variant_keeps_the_arm():
    spec = _quiet_load("so101")
    assert spec.rigid().arm is spec.arm and spec.without_gravity().joints == spec.joints
    paper = load_model("paper")
    mounted = mount(paper, spec.arm)
    assert mounted.joint_names == spec.joint_names
    # the arm replaces the links only: platform and isolator are the paper's, field for field
    assert isinstance(mounted.platform, Platform) and mounted.platform == paper.platform
    assert mounted.isolator == paper.isolator and mounted.gravity == paper.gravity


@pytest.mark.parametrize("robot", ["ur5", "panda", "kinova", "so101"])
def test_mutated_vendor_files_never_crash(robot):
    """Seeded random truncations, byte flips, splices and bad numbers in real URDFs: every
    outcome is a load or a SpecError, never another exception."""
    import re

    data = robot_urdf_path(robot).read_bytes()
    numbers = [m.span() for m in re.finditer(rb"-?\d+\.\d+", data)]
    rng = np.random.default_rng(sum(map(ord, robot)))
    outcomes = {"loaded": 0, "refused": 0}
    for _ in range(100):
        b = bytearray(data)
        kind = rng.integers(4)
        if kind == 0:
            b = b[: rng.integers(len(b))]
        elif kind == 1:
            for _ in range(5):
                b[rng.integers(len(b))] = rng.integers(256)
        elif kind == 2:
            i, j = rng.integers(len(b), size=2)
            b = b[:i] + b[j : j + 200] + b[i:]
        else:
            start, end = numbers[rng.integers(len(numbers))]
            bad = [b"nan", b"-1", b"0", b"1e9", b"3m", b"", b"inf"][rng.integers(7)]
            b = b[:start] + bad + b[end:]
        try:
            tree = parse_urdf(bytes(b), source="mutant.urdf")
            build_arm(tree, tip_link=SHIPPED_ARMS[robot]["tip_link"])
            outcomes["loaded"] += 1
        except SpecError as exc:
            assert "\n" not in str(exc)
            outcomes["refused"] += 1
    assert outcomes["refused"] > 50


def test_point_mass_off_the_axis_is_a_body():
    """An all-zero inertia is a point mass: accepted where it turns about the axis."""
    tree = parse_urdf(_with_inertial(mass="2", ixx="0", iyy="0", izz="0", xyz="0.1 0 0"))
    arm = build_arm(tree)
    assert arm.joint_names == ("j",)


def test_span_is_the_diameter_without_a_pairwise_matrix():
    from scipy.spatial.distance import pdist

    from platvib.model import plausibility as arm_module

    rng = np.random.default_rng(5)
    sets = {
        "cloud": rng.normal(size=(3000, 3)),
        "sphere": (lambda p: p / np.linalg.norm(p, axis=1)[:, None])(rng.normal(size=(2000, 3))),
        "plane": np.c_[rng.random((500, 2)), np.zeros(500)],
        "line": np.outer(rng.random(300), [1.0, 2.0, 3.0]),
        "one_point": np.ones((40, 3)),
        "few": rng.random((5, 3)),
    }
    for name, pts in sets.items():
        assert arm_module._span(pts) == pytest.approx(float(pdist(pts).max()), rel=1e-12), name
    # more hull vertices than the exact cap: an upper bound within a factor 2
    old = arm_module.SPAN_EXACT_POINTS
    try:
        arm_module.SPAN_EXACT_POINTS = 100
        bound = arm_module._span(sets["sphere"])
    finally:
        arm_module.SPAN_EXACT_POINTS = old
    true = float(pdist(sets["sphere"]).max())
    assert true <= bound <= 2 * true


def test_plausibility_check_of_1200_visuals_in_bounded_memory():
    """1,200 boxes on one link (9,601 points): the old pairwise matrix took 5.8 GB."""
    import tracemalloc

    rng = np.random.default_rng(1)
    boxes = "".join(
        f'<visual><origin xyz="{x:.4f} {y:.4f} {z:.4f}"/>'
        '<geometry><box size="0.01 0.01 0.01"/></geometry></visual>'
        for x, y, z in rng.uniform([-0.3, -0.3, 0], [0.3, 0.3, 0.5], (1200, 3))
    )
    tree = parse_urdf(_with_inertial(xyz="0 0 0.1").replace("</inertial>", "</inertial>" + boxes))
    assert len(tree.link("b").geometry_points) == 9600
    tracemalloc.start()
    try:
        found = suspicious_data(tree)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 200e6, peak
    assert not found  # 0.1 kg m^2 on 1 kg within a 0.6 m cloud: plausible
