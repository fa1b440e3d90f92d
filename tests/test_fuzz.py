"""Fuzz the command line with mutated model files, URDFs and CSVs: the input contract.

Every input gives exit 0 with a plausible answer, or exit 2 with one line on stderr; never a
traceback, never a warning printed before the error line. A seeded mutator (no hypothesis:
the cases must be the same on every run) derives hostile files from the built-in models, from a
small URDF arm and a real one (so101), from a CSV record and from modal data; each case runs
``platvib modes`` (some ``sweep``, ``frf``, ``urdf``, ``statespace``, ``control``) or, on the
records, ``estimate`` (every method and hold) and ``identify``, in-process; a fifth of them
also write ``--html`` (its embedded JSON must parse). Names with markup and terminal escapes
are among the mutations: nothing may reach the terminal as a raw control character.

The suite runs :data:`SUITE_CASES` cases (about 20 s here). A larger campaign:
``PLATVIB_FUZZ_CASES=1500 python -m pytest -q tests/test_fuzz.py`` (all findings are listed at
the end, not only the first).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import random
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from platvib.cli import main
from platvib.model.spec import BUILTIN_DIR

#: Cases run by the suite (``PLATVIB_FUZZ_CASES`` overrides it for a campaign).
SUITE_CASES = 300
#: The seed of the mutator (``PLATVIB_FUZZ_SEED`` overrides it).
SEED = 14

HOSTILE_NUMBERS = (
    "0",
    "-0.0",
    "-1",
    "1e-300",
    "5e-324",
    "1e300",
    "1.7976931348623157e308",
    "1e-12",
    "1e12",
    "1e16",
    "nan",
    "inf",
    "-inf",
    "1_000",
    "0x10",
    "99999999999999999999999",
    '"7"',
    "true",
    "[]",
    "[1.0]",
    "{}",
)
HOSTILE_NAMES = (
    "f1_hz",
    "sag_m",
    "peak_ee_z",
    "zeta2",
    "mass_frac1",
    "point",
    "z_s",
    "pitch_s",
    "tool",
    "tool_joint",
    "link1",
    "arm/x",
    "a-->b",
    "<!--",
    "x&y",
    'q"uote',
    "a/b",
    "$x$",
    "",
    " ",
    "é",
    "n" * 300,
    "\\u0001",
    "\\u202e",
    # markup and terminal escapes: a name is text wherever it is shown (HTML, JSON in HTML,
    # XML, the terminal)
    "<!--<script>",
    "</script><b>",
    "x]]>&amp;",
    "\\u001b]0;retitled\\u0007",
    "\\u001b[2J\\u001b[H",
    "a\\rb",
    "\\u2028",
    "\\u009b31m",
)
HOSTILE_LINES = (
    "x = 1",
    "[platform]",
    "[[links]]",
    "[isolator]",
    "[arm]",
    "mass = -1",
    "inertia = [[1.0, 2.0], [3.0]]",
    "gravity = 1e400",
    "v = " + "[" * 900 + "]" * 900,
    "w = " + "{a = " * 300 + "1" + "}" * 300,
    "[configurations]\ndefault = []",
    "name = 7",
    "stiffness = { '*' = 1.0 }",
    'urdf = "/etc/passwd"',
    'urdf = "../../../../etc/hostname"',
    'robot = "nope"',
)


@dataclass
class Case:
    """One fuzz case: its files (name -> bytes) and its command line (``{dir}`` is replaced)."""

    label: str
    files: dict[str, bytes]
    argv: list[str]
    ran: list[str] | None = None  # the command as run (``{dir}`` replaced)


# --------------------------------------------------------------------------- mutators

_NUMBER = re.compile(rb"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.])")
_STRING = re.compile(rb'"[^"\n]*"')


def _mutate_text(data: bytes, rng: random.Random, extra_lines=HOSTILE_LINES) -> tuple[str, bytes]:
    """One mutation of a text file (TOML, URDF or CSV): what was done, and the new bytes."""
    op = rng.choice(
        ("scale", "scale", "scale", "number", "number", "string", "string", "drop", "dup")
        + ("swap", "insert", "truncate", "bytes", "bom")
    )
    lines = data.split(b"\n")
    if op == "scale":  # a legal but odd value: the same number times 10^k
        spots = [m for m in _NUMBER.finditer(data) if float(m.group()) != 0]
        if spots:
            m = rng.choice(spots)
            k = rng.choice((-16, -12, -9, -6, -3, -1, 1, 3, 6, 9, 12))
            value = repr(float(m.group()) * 10.0**k).encode()
            return f"scale@{m.start()} 1e{k}", data[: m.start()] + value + data[m.end() :]
    if op == "number":
        spots = list(_NUMBER.finditer(data))
        if spots:
            m = rng.choice(spots)
            value = rng.choice(HOSTILE_NUMBERS).encode()
            return f"number@{m.start()}={value.decode()}", data[: m.start()] + value + data[
                m.end() :
            ]
    if op == "string":
        spots = list(_STRING.finditer(data))
        if spots:
            m = rng.choice(spots)
            name = rng.choice(HOSTILE_NAMES)
            value = ('"' + name.replace('"', '\\"') + '"').encode()
            return f"string@{m.start()}={name[:20]}", data[: m.start()] + value + data[m.end() :]
    if op == "drop" and len(lines) > 1:
        i = rng.randrange(len(lines))
        return f"drop line {i}", b"\n".join(lines[:i] + lines[i + 1 :])
    if op == "dup" and lines:
        i = rng.randrange(len(lines))
        return f"dup line {i}", b"\n".join(lines[: i + 1] + lines[i:])
    if op == "swap" and len(lines) > 1:
        i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
        return f"swap lines {i},{j}", b"\n".join(lines)
    if op == "insert":
        i = rng.randrange(len(lines) + 1)
        line = rng.choice(extra_lines).encode()
        return f"insert {line[:20]!r} at {i}", b"\n".join(lines[:i] + [line] + lines[i:])
    if op == "truncate":
        n = rng.randrange(len(data) + 1)
        return f"truncate at {n}", data[:n]
    if op == "bytes":
        i = rng.randrange(len(data) + 1)
        junk = rng.choice((b"\x00", b"\xff\xfe", b"\xc3", b"\r", b"\x1b[2J", b"\xe2\x80\xae"))
        return f"bytes {junk!r} at {i}", data[:i] + junk + data[i:]
    return "bom", b"\xef\xbb\xbf" + data


#: Header names for the CSV records: markup, terminal escapes, another column's name.
CSV_NAMES = (
    "<!--<script>",
    "</script><b>",
    "\x1b]0;retitled\x07",
    "\x1b[2J\x1b[H",
    "a\rb",
    "\u202e",
    "\u009b31m",
    "\u2028",
    "",
    " ",
    '"q"',
    "a1",
    "f1",
    "t",
    "time_s",
)


def _mutate_csv(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    """One mutation of a numeric CSV with a header: names, channels and rows a user's logger
    or a hostile file could hold (constant, clipped, out of order, gaps, many columns)."""
    lines = data.decode("utf-8", "replace").rstrip("\n").split("\n")
    head, rows = lines[0].split(","), [r.split(",") for r in lines[1:]]
    if not rows or any(len(r) != len(head) for r in rows):
        return _mutate_text(data, rng)
    try:
        return _mutate_rows(head, rows, rng)
    except ValueError:  # a cell an earlier mutation made text: mutate the bytes instead
        return _mutate_text(data, rng)


def _mutate_rows(head: list[str], rows: list[list[str]], rng: random.Random):
    """:func:`_mutate_csv` on the parsed cells (ValueError: a cell is not a number)."""
    j = rng.randrange(len(head))
    op = rng.choice(
        ("name", "name", "dupname", "const", "clip", "tile", "reverse", "gap", "cols", "colscale")
        + ("sine", "last", "short", "cell")
    )
    if op == "name":
        head[j] = rng.choice(CSV_NAMES)
    elif op == "dupname":
        head[j] = head[rng.randrange(len(head))]
    elif op == "const":
        for r in rows:
            r[j] = "1.0" if rng.random() < 0.5 else "0"
    elif op == "clip":
        v = np.array([float(r[j]) for r in rows])
        lim = 0.5 * np.max(np.abs(v))
        for r, x in zip(rows, np.clip(v, -lim, lim)):
            r[j] = repr(float(x))
    elif op == "tile":
        rows = rows * 3
    elif op == "reverse":
        rows = rows[::-1]
    elif op == "gap":
        i = rng.randrange(len(rows))
        rows = rows[:i] + rows[i + max(1, len(rows) // 10) :]
    elif op == "cols":
        k = rng.choice((2, 50, 300))
        head += [f"c{i}" for i in range(k)]
        for r in rows:
            r += [r[j]] * k
    elif op == "colscale":
        f = rng.choice((1e300, 1e-300, -1.0, 1e12))
        for r in rows:
            r[j] = repr(float(r[j]) * f)
    elif op == "sine":  # a force (or a channel) far outside the band: 90 Hz at 200 Hz
        with np.errstate(invalid="ignore"):  # a time of inf from an earlier mutation
            for r in rows:
                r[j] = repr(float(np.sin(2 * np.pi * 90.0 * float(r[0]))))
    elif op == "last":  # not ending at rest
        rows[-1][j] = rng.choice(("5", "-1e3", "nan"))
    elif op == "short":
        rows = rows[: rng.choice((0, 1, 2, 5, 40))]
    else:
        rows[rng.randrange(len(rows))][j] = rng.choice(HOSTILE_NUMBERS + ("", "x", "1e999"))
    text = "\n".join([",".join(head)] + [",".join(r) for r in rows]) + "\n"
    return f"csv {op} col {j}", text.encode("utf-8", "surrogatepass")


def _urdf_lines() -> tuple[str, ...]:
    box = '<visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual>'
    return (
        '<?xml version="1.0" encoding="foo"?>',
        '<?xml version="1.0" encoding="rot13"?>',
        '<!DOCTYPE r [<!ENTITY e SYSTEM "file:///etc/passwd">]>',
        "<link/>",
        '<link name="b"/>',
        '<joint name="x" type="floating"><parent link="a"/><child link="b"/></joint>',
        '<inertial><mass value="1"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>'
        "</inertial>",
        '<mimic joint="j1"/>',
        "<x>" * 40 + "</x>" * 40,
        '<link name="many">' + box * 1200 + "</link>",
        '<xi:include href="file:///etc/passwd" xmlns:xi="http://www.w3.org/2001/XInclude"/>',
    )


_TWO_LINK = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="10.0" velocity="1.0"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.1 0 0.05" rpy="0 0 0"/><mass value="2.0"/>
      <inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="0.2 0.05 0.05"/></geometry></visual>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0 0" rpy="1.5707963 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="10.0" velocity="1.0"/>
  </joint>
  <link name="l2">
    <inertial><origin xyz="0.1 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.005" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="tip" type="fixed"><parent link="l2"/><child link="tcp"/>
    <origin xyz="0.2 0 0"/></joint>
  <link name="tcp"/>
</robot>
"""

_URDF_MODEL = """name = "urdf_arm"
[platform]
mass = 120.0
inertia = [8.0, 10.0, 12.0]
height = 0.3
[isolator]
unsprung_mass = 30.0
unsprung_inertia = [1.0, 1.0, 1.0]
stiffness = 1.0e5
damping_ratio = 0.2
[arm]
urdf = "arm.urdf"
stiffness = { "*" = 2.0e3, j2 = 1.5e3 }
damping_ratio = 0.05
"""


_SO101_MODEL = _URDF_MODEL.replace('{ "*" = 2.0e3, j2 = 1.5e3 }', "50.0")

_ROCKING_LINES = """
motion = "heave-pitch-roll"
[[platform.wheels]]
xyz = [0.4, 0.3, -0.2]
[[platform.wheels]]
xyz = [0.4, -0.3, -0.2]
[[platform.wheels]]
xyz = [-0.4, 0.3, -0.2]
[[platform.wheels]]
xyz = [-0.4, -0.3, -0.2]
"""


def _rocking_paper() -> bytes:
    """The paper's model on four wheels and four isolator mounts (heave, pitch and roll)."""
    text = (BUILTIN_DIR / "paper.toml").read_text()
    head, rest = text.split("[isolator]", 1)
    iso, tail = rest.split("[[links]]", 1)
    keep = [ln for ln in iso.splitlines() if ln.startswith(("unsprung_", "[", "#")) or not ln]
    mounts = "".join(
        f"[[isolator.mounts]]\nxyz = [{x}, {y}, -0.1]\nstiffness = 3.75e4\ndamping_ratio = 0.2\n"
        for x, y in ((0.4, 0.3), (0.4, -0.3), (-0.4, 0.3), (-0.4, -0.3))
    )
    head = head.replace("[platform]", "[platform]" + _ROCKING_LINES.split("[[", 1)[0], 1)
    wheels = "[[" + _ROCKING_LINES.split("[[", 1)[1]
    text = head + wheels + "\n[isolator]\n" + "\n".join(keep) + "\n" + mounts + "\n[[links]]" + tail
    return text.encode()


def _csv_record() -> bytes:
    """A 1-DOF record (m = 1 kg, k = 1e3 N/m, c = 2 N s/m) under a chirp force, by lsim."""
    from scipy import signal

    t = np.arange(1500) * 1e-3
    force = np.sin(2 * np.pi * (1 + 15 * t) * t)
    _, y, _ = signal.lsim(([1.0], [1.0, 2.0, 1e3]), force, t)
    rows = ["t,f,y"] + [f"{a:.6f},{b:.9f},{c:.12e}" for a, b, c in zip(t, force, y)]
    return ("\n".join(rows) + "\n").encode()


def _modal_record() -> bytes:
    """Modal data of the paper's model at four poses (platvib.apps.identify.simulate_modes)."""
    import tempfile

    from platvib.apps.identify import simulate_modes, write_modal_csv
    from platvib.model.spec import load_model

    spec = load_model("paper")
    poses = np.random.default_rng(3).uniform(-2.0, 2.0, size=(4, len(spec.joints)))
    data = simulate_modes(spec, poses, 3, shape_dofs=("z_s",), seed=1)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "modes.csv"
        write_modal_csv(data, path)
        return path.read_bytes()


def _modal_csv() -> bytes:
    """A 2-DOF chain (7.1 and 14.2 Hz) under a band-limited force on mass 2, by lsim (60 s at
    200 Hz, damping about 2 %): columns t, f1, a1, a2 (displacements)."""
    from scipy import signal

    m, k = np.diag([1.0, 0.5]), np.array([[6e3, -2e3], [-2e3, 2e3]])
    c = 4e-4 * k + 0.8 * m
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
    b = np.vstack([np.zeros((2, 1)), np.linalg.solve(m, [[0.0], [1.0]])])
    t = np.arange(12000) / 200.0
    force = signal.lfilter(*signal.butter(4, 0.6), np.random.default_rng(1).standard_normal(12000))
    _, y, _ = signal.lsim(
        (a, b, np.hstack([np.eye(2), np.zeros((2, 2))]), np.zeros((2, 1))), force, t
    )
    rows = ["t,f1,a1,a2"] + [
        f"{u:.6f},{v:.9g},{w:.9g},{x:.9g}" for u, v, w, x in zip(t, force, *y.T)
    ]
    return ("\n".join(rows) + "\n").encode()


def _profile_csv() -> bytes:
    """A rest-to-rest acceleration profile: +1 m/s^2 for 0.5 s, coast, -1 m/s^2 (5 ms steps)."""
    t = np.arange(0, 1.505, 0.005)
    acc = np.where(t < 0.5, 1.0, np.where(t > 1.0, -1.0, 0.0))
    acc[0] = acc[-1] = 0.0
    rows = ["time_s,acceleration_m_s2"] + [f"{u:.4f},{v:g}" for u, v in zip(t, acc)]
    return ("\n".join(rows) + "\n").encode()


def _road_csv() -> bytes:
    """A road: flat, a 1 cm plateau 20 cm long with 5 cm ramps, flat (2 mm steps along 1 m)."""
    x = np.arange(0, 1.0, 0.002)
    h = 0.01 * np.clip(np.minimum((x - 0.3) / 0.05, (0.6 - x) / 0.05), 0.0, 1.0)
    rows = ["distance_m,height_m"] + [f"{u:.4f},{v:.6g}" for u, v in zip(x, h)]
    return ("\n".join(rows) + "\n").encode()


def _seeds() -> list[tuple[str, dict[str, bytes], str, list[str]]]:
    """(label, files, the file to mutate, command) of every seed input."""
    modes = ["modes", "{dir}/m.toml", "--json"]
    paper = (BUILTIN_DIR / "paper.toml").read_bytes()
    seeds = [
        ("paper", {"m.toml": paper}, "m.toml", modes),
        ("rocking", {"m.toml": _rocking_paper()}, "m.toml", modes),
        ("ur5", {"m.toml": (BUILTIN_DIR / "ur5.toml").read_bytes()}, "m.toml", modes),
    ]
    files = {"m.toml": _URDF_MODEL.encode(), "arm.urdf": _TWO_LINK.encode()}
    seeds += [("urdf-model", files, "m.toml", modes), ("urdf", files, "arm.urdf", modes)]
    try:
        from platvib.model.arm import robot_urdf_path

        so101 = robot_urdf_path("so101").read_bytes()
        files = {"m.toml": _SO101_MODEL.encode(), "arm.urdf": so101}
        seeds.append(("so101", files, "arm.urdf", modes))
    except Exception:  # example-robot-data without so101: the small arm is enough
        pass
    csv = ["estimate", "{dir}/r.csv", "--json"]
    seeds.append(("csv", {"r.csv": _csv_record()}, "r.csv", csv))
    ident = ["identify", "{dir}/m.toml", "{dir}/modes.csv", "--json"]
    files = {"m.toml": paper, "modes.csv": _modal_record()}
    seeds.append(("identify", files, "modes.csv", ident))
    seeds.append(("identify-model", files, "m.toml", ident))
    psd = "frequency_hz,psd\n" + "".join(
        f"{f:.3f},{1e-6 / (1 + f * f):.6e}\n" for f in np.linspace(0.5, 100.0, 60)
    )
    seeds.append(("psd", {"p.csv": psd.encode()}, "p.csv", [PSD_COMMAND, "{dir}/p.csv"]))
    drive = ["move", "{dir}/m.toml", "--distance", "0.5", "--vmax", "0.5", "--amax", "1", "--json"]
    seeds.append(("move", {"m.toml": paper}, "m.toml", drive))
    profile = ["move", "paper", "--profile", "{dir}/p.csv", "--json"]
    seeds.append(("move-profile", {"p.csv": _profile_csv()}, "p.csv", profile))
    road = ["move", "paper", "--road", "{dir}/r.csv", "--speed", "1", "--json"]
    seeds.append(("move-road", {"r.csv": _road_csv()}, "r.csv", road))
    modal = ["modal", "{dir}/rec.csv", "--outputs", "a1,a2", "--band", "6,40", "--json"]
    rec = {"rec.csv": _modal_csv()}
    seeds.append(("modal", rec, "rec.csv", modal[:4] + ["--inputs", "f1"] + modal[4:]))
    seeds.append(("modal-oma", rec, "rec.csv", modal))
    return seeds


#: Not a command: the ground-PSD CSV loader (``platvib isolate --psd``), called directly (an
#: isolator search per case would take seconds).
PSD_COMMAND = "(psd_from_csv)"


def _psd_main(argv: list[str]) -> int:
    """``psd_from_csv`` with the command line's error contract (one line, exit 2)."""
    import sys

    from platvib.analysis.excitation import psd_from_csv
    from platvib.errors import PlatvibError

    try:
        psd = psd_from_csv(argv[1])
        values = psd(np.linspace(1.0, 100.0, 50))
    except PlatvibError as exc:
        sys.stderr.write(f"platvib isolate: error: {exc}\n")
        return 2
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        sys.stderr.write(f"a PSD with values {values[:3]}\n")
        return 1
    return 0


#: The estimators and intersample models ``estimate`` is fuzzed with.
ESTIMATE_METHODS = ("auto", "ekf", "frequency")
ESTIMATE_HOLDS = ("auto", "band-limited", "zoh", "foh")


#: Values of ``platvib move``'s flags (a case sets one or two of them).
MOVE_FLAGS = {
    "--axis": ("x", "y", "yaw"),
    "--distance": ("0", "-0.5", "1e-12", "1e6", "nan", "inf", "3.14"),
    "--vmax": ("0", "-1", "1e-9", "1e9", "nan", "inf"),
    "--amax": ("0", "-1", "1e-9", "1e9", "nan", "inf"),
    "--jerk": ("0", "-1", "1e-6", "1e9", "nan", "inf", "10"),
    "--shaper": ("none", "zv", "zvd", "ei", "ei2", "opt", "auto"),
    "--robustness": ("0", "-0.1", "0.99", "1", "5", "nan", "1e-9"),
    "--tolerance": ("0", "-1", "1e-300", "1e9", "nan", "inf"),
    "--samples": ("0", "-1", "1", "3"),
    "--payload": ("0", "-1", "1e-300", "1e6", "nan", "inf", "2"),
    "--seed": ("-1", "99999999999999999999"),
    "--q": ("=1,2,3", "=nan,0,0,0,0,0", "=1e308,0,0,0,0,0"),
    "--config": ("home", "nope", "\x1b[2J"),
    "--plot": ("{dir}/h.png", "{dir}/h.svg", "{dir}/h.txt"),
    "--speed": ("0", "-1", "1e-9", "1e9", "nan", "1"),
    "--bump": ("0.01,0.1", "0,0.1", "0.01,0", "-1,1", "nan,1", "1e308,1e-308", "1"),
}
#: Values of ``platvib modal``'s flags.
MODAL_FLAGS = {
    "--inputs": ("f1", "a1", "nope", "f1,f1", "t", "f1,a1", "<!--<script>", "\x1b]0;x\x07"),
    "--outputs": ("a1", "a1,a1", "f1,a1", "t", "nope", "a2", ",", "\x1b[2J"),
    "--band": ("0,40", "40,6", "6,6", "6,1e9", "nan,40", "-5,40", "6", "6,40,50", "1e-300,40"),
    "--method": ("auto", "plscf", "hammer", "ssi-cov", "ssi-data"),
    "--time": ("a1", "nope", "f1"),
    "--sensors": ("a1=z_s,a2=theta1", "a1=nope", "a1=ee_z,a1=ee_z", "zz=ee_z", "a1=", "x"),
    "--model": ("paper", "nope", "ur5"),
    "--to-identify": ("{dir}/id.csv", "{dir}", "{dir}/no/such/id.csv"),
    "--config": ("home", "nope"),
    "--q": ("=1,2,3", "=nan,0,0,0,0,0"),
    "--plot": ("{dir}/s.png", "{dir}/s.svg"),
}
#: Shapers fast enough for the suite (the campaign, ``full``, takes every one).
SUITE_SHAPERS = ("none", "zv")


def _flags(argv: list[str], table: dict, rng: random.Random, full: bool) -> list[str]:
    """Set one or two of a command's flags to a hostile value (replacing the seed's)."""
    for flag in rng.sample(sorted(table), rng.choice((1, 1, 2))):
        value = rng.choice(table[flag])
        if flag in argv:
            i = argv.index(flag)
            del argv[i : i + 2]
        if value.startswith("="):
            argv.append(flag + value)
        else:
            argv += [flag, value]
    if argv[0] == "move" and not full:
        if "--shaper" in argv:
            i = argv.index("--shaper")
            del argv[i : i + 2]
        argv += ["--shaper", rng.choice(SUITE_SHAPERS)]
        for slow in ("--samples",):
            if slow in argv:
                i = argv.index(slow)
                del argv[i : i + 2]
    return argv


def _command(argv: list[str], rng: random.Random, full: bool = False) -> list[str]:
    """The command of a case: mostly the seed's, sometimes another (and options); a fifth
    of the cases also write an HTML report (``--html``), whose JSON must parse. ``full``
    (the campaign) lets ``move`` take its slow shapers and ``--samples``."""
    if argv[0] == "move":
        argv = _flags(argv, MOVE_FLAGS, rng, full) if rng.random() < 0.6 else argv
        if not full and "--shaper" not in argv:
            argv += ["--shaper", rng.choice(SUITE_SHAPERS)]
    elif argv[0] == "modal" and rng.random() < 0.6:
        argv = _flags(argv, MODAL_FLAGS, rng, full)
    elif argv[0] == "estimate":
        argv += ["--method", rng.choice(ESTIMATE_METHODS), "--hold", rng.choice(ESTIMATE_HOLDS)]
    elif argv[0] == "modes":
        model = argv[1]
        u = rng.random()
        if u < 0.1:
            argv = ["sweep", model, "--samples", "6", "--fields", "f,sag", "--quiet"]
            argv += ["--out", "{dir}/sweep"]
        elif u < 0.17:
            argv = ["frf", model, "--points", "40", "--json"]
        elif u < 0.22:
            argv = ["urdf", model, "-o", "{dir}/out.urdf"]
        elif u < 0.25:
            argv = ["urdf", model, "--json"]
        elif u < 0.31:
            suffix = rng.choice((".json", ".npz", ".mat", ".MAT", ".NPZ"))
            argv = ["statespace", model, "-o", "{dir}/ss" + suffix, "--json"]
        elif u < 0.33:
            argv = ["control", model, "--samples", "2", "--json"]
        if argv[0] not in ("urdf",) and rng.random() < 0.2:
            argv.append(rng.choice(("--no-gravity", "--rigid")))
    if argv[0] in HTML_COMMANDS and rng.random() < 0.2:
        argv += ["--html", "{dir}/report.html"]
    return argv


#: Commands that take ``--html`` (estimate, identify, statespace, sweep and urdf do not yet).
HTML_COMMANDS = ("modes", "frf", "control", "analyze", "verify", "map", "isolate", "move", "modal")


#: The share of its turns a slow seed keeps in the suite (a modal fit takes seconds); the
#: campaign (``full``) keeps every turn.
SUITE_SHARE = {"move": 0.5, "move-profile": 0.5, "modal": 0.3, "modal-oma": 0.5}


def make_cases(n: int, seed: int = SEED, full: bool = False) -> list[Case]:
    """``n`` mutated cases, the same for the same seed (``full``: see :func:`_command`)."""
    rng = random.Random(seed)
    seeds = _seeds()
    cases = []
    for k in range(n):
        label, files, target, argv = seeds[k % len(seeds)]
        if not full and rng.random() > SUITE_SHARE.get(label, 1.0):  # a cheaper seed instead
            label, files, target, argv = seeds[k % 9]
        files = dict(files)
        data = files[target]
        done = []
        extra = _urdf_lines() if target.endswith(".urdf") else HOSTILE_LINES
        for _ in range(rng.choice((1, 1, 1, 2, 3))):
            if target.endswith(".csv") and argv[0] in ("move", "modal") and rng.random() < 0.6:
                what, data = _mutate_csv(data, rng)
            else:
                what, data = _mutate_text(data, rng, extra)
            done.append(what)
        files[target] = data
        command = _command(list(argv), rng, full)
        cases.append(Case(f"{k}:{label}:{'; '.join(done)}", files, command))
    return cases


# --------------------------------------------------------------------------- the contract


def _show(message, category, filename, lineno, file=None, line=None):
    """Print a warning as the command line does (to the current stderr)."""
    import sys

    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def run_case(case: Case, tmp: Path) -> tuple[int | str, str, str]:
    """Run a case in-process: exit status (or the escaped exception), stdout, stderr."""
    tmp.mkdir(parents=True, exist_ok=True)
    for name, data in case.files.items():
        (tmp / name).write_bytes(data)
    argv = case.ran = [a.replace("{dir}", str(tmp)) for a in case.argv]
    out, err = io.StringIO(), io.StringIO()
    with (
        warnings.catch_warnings(),
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        warnings.simplefilter("always")
        warnings.showwarning = _show
        try:
            status: int | str = _psd_main(argv) if argv[0] == PSD_COMMAND else main(argv)
        except SystemExit as exc:  # argparse
            status = exc.code if isinstance(exc.code, int) else 2
        except BaseException as exc:  # a traceback a user would see
            status = f"{type(exc).__name__}: {str(exc)[:200]}"
    return status, out.getvalue(), err.getvalue()


#: Control characters a terminal acts on (escape sequences, bell, carriage return, C1).
_RAW_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def violation(case: Case, status, stdout: str, stderr: str) -> str | None:
    """What breaks the contract in a case's outcome, or None."""
    if isinstance(status, str):
        return f"traceback: {status}"
    if "Traceback" in stderr:
        return "traceback on stderr"
    raw = _RAW_CONTROL.search(stdout + stderr)
    if raw:
        return f"a raw control character {raw.group()!r} on the terminal"
    problem = _html_problem(case) if status == 0 else None
    if problem:
        return problem
    if status == 2:
        lines = stderr.splitlines()
        if len(lines) != 1:
            return f"exit 2 with {len(lines)} stderr lines: {stderr[:300]!r}"
        if "error" not in lines[0]:
            return f"exit 2 without an error line: {lines[0][:200]!r}"
        return None
    if status != 0:
        return f"exit {status}"
    if case.argv[0] == "urdf":
        import pinocchio as pin

        ran = case.ran or case.argv
        try:
            if "-o" in ran:
                pin.buildModelFromUrdf(ran[ran.index("-o") + 1])
            else:
                pin.buildModelFromXML(json.loads(stdout)["urdf"])
        except Exception as exc:
            return f"exit 0 with a URDF Pinocchio refuses: {str(exc)[:200]}"
    if case.argv[0] == "frf":
        try:
            json.loads(stdout)
        except ValueError:
            return f"exit 0 without JSON: {stdout[:200]!r}"
    if case.argv[0] == "modes":
        try:
            doc = json.loads(stdout)
        except ValueError:
            return f"exit 0 without JSON: {stdout[:200]!r}"
        f = np.asarray(doc.get("natural_frequencies_hz", []), dtype=float)
        if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f < 0):
            return f"exit 0 with frequencies {f[:5]}"
        if f.size != len(doc.get("dof_names", [])):
            return "exit 0 with a mode count that is not the DOF count"
    return None


def _html_problem(case: Case) -> str | None:
    """A written HTML report whose embedded JSON does not parse (a name broke it)."""
    ran = case.ran or case.argv
    if "--html" not in ran:
        return None
    path = Path(ran[ran.index("--html") + 1])
    if not path.exists():
        return "exit 0 without the HTML report"
    text = path.read_text(encoding="utf-8")
    blocks = re.findall(r'<script type="application/json" id="[^"]*">(.*?)</script>', text, re.S)
    if not blocks:
        return "an HTML report without its JSON"
    for body in blocks:
        try:
            json.loads(body)
        except ValueError as exc:
            return f"an HTML report whose JSON does not parse: {exc}"
    return None


def _cases_from_env() -> int:
    return int(os.environ.get("PLATVIB_FUZZ_CASES", SUITE_CASES))


@pytest.mark.slow
def test_fuzzed_inputs_exit_0_or_one_line(tmp_path):
    n = _cases_from_env()
    seed = int(os.environ.get("PLATVIB_FUZZ_SEED", SEED))
    findings, outcomes = [], {0: 0, 2: 0}
    for i, case in enumerate(make_cases(n, seed)):
        status, stdout, stderr = run_case(case, tmp_path / f"c{i}")
        if status in outcomes:
            outcomes[status] += 1
        problem = violation(case, status, stdout, stderr)
        if problem:
            findings.append(f"{case.label}: {problem}")
    assert not findings, f"{len(findings)} of {n} cases break the contract:\n" + "\n".join(
        findings[:60]
    )
    assert outcomes[0] > n // 20 and outcomes[2] > n // 4, outcomes  # both kinds exercised


def test_the_mutator_is_deterministic():
    a, b = make_cases(30), make_cases(30)
    assert [c.label for c in a] == [c.label for c in b]
    assert all(x.files == y.files for x, y in zip(a, b))
    assert len({c.label.split(":", 2)[2] for c in a}) > 20


@pytest.mark.parametrize(
    "status, stderr, ok",
    [
        (0, "", True),
        (2, "platvib modes: error: m.toml: mass: bad\n", True),
        (2, "x.py:3: RuntimeWarning: overflow\nplatvib modes: error: m.toml: bad\n", False),
        ("LinAlgError: Matrix is not positive definite", "", False),
        (1, "", False),
    ],
)
def test_the_contract_check_itself(status, stderr, ok):
    case = Case("t", {}, ["sweep"])
    assert (violation(case, status, "", stderr) is None) is ok


def test_warnings_before_an_error_are_held_and_shown_on_success(tmp_path, capsys):
    """A sanity warning (stiffness 1e6 too small) then 'statically unstable': one line."""
    text = (BUILTIN_DIR / "paper.toml").read_text()
    soft = re.sub(r"stiffness = 10000\.0", "stiffness = 0.01", text, count=2)
    assert soft != text
    (tmp_path / "soft.toml").write_text(soft)
    assert main(["modes", str(tmp_path / "soft.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err and ": warning:" not in err
    assert main(["modes", str(tmp_path / "soft.toml"), "--no-gravity"]) == 0
    err = capsys.readouterr().err
    assert "platvib modes: warning:" in err and "error" not in err


# --------------------------------------------------------------------------- findings kept


def test_control_with_a_wrist_joint_1e12_softer_is_one_line(tmp_path, capsys):
    """ur5 with one wrist stiffness scaled by 1e-12: the Riccati equation has no finite
    solution (numpy's LinAlgError escaped): one line, exit 2, naming the stiffness."""
    text = (BUILTIN_DIR / "ur5.toml").read_text()
    soft = text.replace("wrist_2_joint = 2800.0", "wrist_2_joint = 2.8e-9")
    assert soft != text
    (tmp_path / "m.toml").write_text(soft)
    assert main(["control", str(tmp_path / "m.toml"), "--samples", "2", "--json"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err and "stiffness" in err


def test_identify_with_a_frequency_of_the_largest_double_is_one_line(tmp_path, capsys):
    """A frequency_hz cell of 1.7976931348623157e308: its squared residual overflows the fit
    (scipy's "Residuals are not finite", or an answer with null residuals): refused."""
    lines = _modal_record().decode().splitlines()
    col = lines[0].split(",").index("frequency_hz")
    row = lines[2].split(",")
    row[col] = "1.7976931348623157e308"
    lines[2] = ",".join(row)
    (tmp_path / "modes.csv").write_text("\n".join(lines) + "\n")
    assert main(["identify", "paper", str(tmp_path / "modes.csv"), "--json"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "frequency_hz" in err and "modes.csv" in err
    row[col] = "2.5"  # an ordinary value there: answered
    std = lines[0].split(",").index("std_hz")
    row[std] = "1e999"  # read as inf: not a standard deviation
    lines[2] = ",".join(row)
    (tmp_path / "modes.csv").write_text("\n".join(lines) + "\n")
    assert main(["identify", "paper", str(tmp_path / "modes.csv"), "--json"]) == 2
    assert "std_hz" in capsys.readouterr().err
