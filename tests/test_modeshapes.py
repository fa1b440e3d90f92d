"""Mode drawings: the geometry they are built from (bodies' corners per mode displacement).

A pure pitch (roll) mode of a symmetric rocking platform must tilt the drawn platform box
by the mode's pitch (roll) angle; the arm must stay on the box, the mounts end on the
bodies, the box has the model's size or says it is schematic.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from platvib.analysis.geometry import auto_scale, mode_scene, scene
from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes
from platvib.cli.main import main
from platvib.errors import SpecError
from platvib.model.spec import load_model, parse_model

# A platform on four symmetric mounts and wheels with a negligible arm at its CoM: heave,
# pitch and roll decouple (pure pitch and pure roll modes).
DOC = {
    "name": "box",
    "gravity": 0.0,
    "platform": {
        "mass": 200.0,
        "inertia": [15.0, 30.0, 40.0],
        "height": 0.3,
        "motion": "heave-pitch-roll",
        "wheels": [{"xyz": [sx * 0.5, sy * 0.3, -0.3]} for sx in (1, -1) for sy in (1, -1)],
    },
    "isolator": {
        "unsprung_mass": 30.0,
        "unsprung_inertia": [2.0, 3.0, 4.0],
        "mounts": [
            {"xyz": [sx * 0.5, sy * 0.3, -0.1], "stiffness": 5e4, "damping_ratio": 0.1}
            for sx in (1, -1)
            for sy in (1, -1)
        ],
    },
    "links": [
        {
            "name": "theta1",
            "d": 0.1,
            "mass": 1e-6,
            "com": [0.0, 0.0, 0.0],
            "inertia": [1e-8, 1e-8, 1e-8],
            "stiffness": 1.0,
            "damping": 0.0,
        }
    ],
}


def _box_modes(**platform):
    doc = copy.deepcopy(DOC)
    doc["platform"].update(platform)
    return modes(linearize(parse_model(doc, source="box.toml")))


def _pure(result, dof: str) -> int:
    """The mode whose shape is (to 1e-6) only ``dof``."""
    names = result.linear.free_names
    shapes = result.shapes / np.linalg.norm(result.shapes, axis=0)
    i = int(np.argmax(np.abs(shapes[names.index(dof)])))
    assert abs(shapes[names.index(dof), i]) > 1 - 1e-6, shapes[:, i]
    return i


@pytest.mark.parametrize("dof", ["pitch_s", "roll_s"])
def test_pure_rocking_mode_tilts_the_platform(dof):
    result = _box_modes()
    i = _pure(result, dof)
    names = result.linear.free_names
    scale = auto_scale(result, i)
    angle = scale * result.shapes[names.index(dof), i]
    assert abs(angle) > 0.01  # drawn visibly
    rest, moved = mode_scene(result, i, 0.0), mode_scene(result, i, scale)
    assert rest.box("platform").tilt() == pytest.approx((0.0, 0.0), abs=1e-15)
    pitch, roll = moved.box("platform").tilt()
    want = (angle, 0.0) if dof == "pitch_s" else (0.0, angle)
    assert (pitch, roll) == pytest.approx(want, abs=1e-12)
    # the corners: the front (+x) edge goes down by 2 hx sin(pitch) against the rear edge
    # in pitch, the left (+y) edge up by 2 hy sin(roll) in roll (the front view shows it)
    box = moved.box("platform")
    c, hx, hy = box.corners, box.half[0], box.half[1]
    front, left = c[:, 0] > box.centre[0], c[:, 1] > box.centre[1]
    dz_x = c[front, 2].mean() - c[~front, 2].mean()
    dz_y = c[left, 2].mean() - c[~left, 2].mean()
    if dof == "pitch_s":
        assert dz_x == pytest.approx(-2 * hx * math.sin(angle), rel=1e-12)
        assert abs(dz_y) < 1e-12
    else:
        assert dz_y == pytest.approx(2 * hy * math.sin(angle), rel=1e-12)
        assert abs(dz_x) < 1e-12
    # the unsprung body follows the (still) ground; the arm base sits on the tilted box
    assert moved.box("unsprung").tilt() == pytest.approx((0.0, 0.0), abs=1e-15)
    base = box.centre + box.rotation @ np.array([0.0, 0.0, 0.0])
    np.testing.assert_allclose(moved.arm[1], base, atol=1e-12)
    tip_rest = rest.arm[-1] - rest.box("platform").centre
    np.testing.assert_allclose(moved.tool - box.centre, box.rotation @ tip_rest, atol=1e-12)


def test_mounts_and_wheels_follow_their_bodies():
    result = _box_modes()
    i = _pure(result, "pitch_s")
    sc = mode_scene(result, i, 0.2)
    box = sc.box("platform")
    assert len(sc.mounts) == 4 and len(sc.wheels) == 4 and sc.contacts.shape == (4, 3)
    for spring, mount in zip(sc.mounts, DOC["isolator"]["mounts"]):
        top = box.centre + box.rotation @ np.asarray(mount["xyz"])
        np.testing.assert_allclose(spring[-1], top, atol=1e-12)
        bottom = sc.box("unsprung")
        assert spring[0][2] == pytest.approx(bottom.centre[2] + bottom.half[2], abs=1e-12)
    # wheels on the unsprung body (prescribed): at the ground, contacts as the model says
    want = np.array([w["xyz"] for w in DOC["platform"]["wheels"]]) + [0.0, 0.0, 0.3]
    np.testing.assert_allclose(sc.contacts, want, atol=1e-12)


def test_box_size_from_the_model_or_schematic():
    sized = _box_modes(size=[1.2, 0.8, 0.25])
    box = scene(sized.linear).box("platform")
    np.testing.assert_allclose(2 * box.half, [1.2, 0.8, 0.25])
    assert not box.schematic
    assert scene(_box_modes().linear).box("platform").schematic
    for bad in ([1.0, 0.5], [1.0, -0.5, 0.2], [1.0, 0.5, "x"]):
        with pytest.raises(SpecError, match="size"):
            _box_modes(size=bad)


def test_heave_models_draw_boxes_and_the_arm():
    """The built-in model (heave): its box is level in every mode, the arm moves."""
    result = modes(linearize(load_model("paper")))
    for i in range(result.linear.n):
        sc = mode_scene(result, i, auto_scale(result, i))
        assert sc.box("platform").tilt() == pytest.approx((0.0, 0.0), abs=1e-15)
        assert sc.arm.shape == (len(result.linear.spec.joint_names) + 2, 3)
    rigid = modes(linearize(load_model("paper").rigid()))
    assert [b.name for b in scene(rigid.linear).boxes] == ["platform"]


@pytest.mark.slow
def test_figure_any_modes_legend_and_formats(tmp_path, capsys):
    from platvib.plot import mode_shapes

    result = _box_modes()
    fig = mode_shapes(result, [0, 2, 3])
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "tool" in texts and "at rest" in texts and "isolator mounts" in texts
    assert "platform (schematic size)" in texts and "wheels" in texts
    scales = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts]
    assert len(scales) == 3 and all(s.startswith("displacements x ") for s in scales)
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert sum("front view (y-z)" in t for t in titles) == 3
    path = tmp_path / "m.svg"
    assert main(["modes", "--plot", str(path), "--modes", "1,5,7"]) == 0
    assert path.read_text().lstrip().startswith("<?xml")
    assert main(["modes", "--plot", str(tmp_path / "m.pdf"), "--modes", "2"]) == 0
    assert (tmp_path / "m.pdf").read_bytes()[:4] == b"%PDF"
    assert main(["modes", "--plot", str(tmp_path / "m.png"), "--modes", "1,9"]) == 2
    assert "--modes" in capsys.readouterr().err


@pytest.mark.slow
def test_gif_reports_progress(tmp_path, capsys):
    """animate_mode calls progress once per frame; stderr_progress writes a line (after 0 s)."""
    from platvib.plot import animate_mode
    from platvib.plot.modeshapes import stderr_progress

    calls = []
    result = _box_modes()
    path = tmp_path / "m.gif"
    animate_mode(result, 1, path=path, frames=3, progress=lambda i, n: calls.append((i, n)))
    assert calls == [(1, 3), (2, 3), (3, 3)] and path.read_bytes()[:3] == b"GIF"
    report = stderr_progress("modes --gif", after_s=0.0, every_s=0.0)
    report(2, 3)
    assert "modes --gif: 2/3 frames" in capsys.readouterr().err
    quiet = stderr_progress("modes --gif", after_s=3600.0)
    quiet(3, 3)
    assert capsys.readouterr().err == ""


def _pixels(path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


@pytest.mark.slow
def test_figures_drawn_again_equal_fresh_ones(tmp_path):
    """mode_shape_files / bode_files reuse one figure: each file equals a fresh figure's,
    pixel for pixel (nothing of the previous drawing stays: the isolated model's mounts and
    unsprung box are gone from the rigid model's figure drawn after it)."""
    from platvib.analysis.frf import frequency_grid, frf
    from platvib.plot import bode, bode_files, mode_shape_files, mode_shapes

    spec = load_model("paper")
    results = [modes(linearize(spec)), modes(linearize(spec.rigid()))]
    jobs = [(r, tmp_path / f"re_{k}.png", f"figure {k}") for k, r in enumerate(results)]
    mode_shape_files(jobs, indices=[0, 2])
    for k, r in enumerate(results):
        mode_shapes(r, [0, 2], path=tmp_path / f"fresh_{k}.png", title=f"figure {k}")
        assert np.array_equal(
            _pixels(tmp_path / f"re_{k}.png"), _pixels(tmp_path / f"fresh_{k}.png")
        )
    responses = [frf(r.linear, ("theta6", "ee_z"), frequency_grid(1.0, 100.0, 50)) for r in results]
    bode_files(responses, ["a", "b"], [(o, tmp_path / f"b_{o}.png", o) for o in ("theta6", "ee_z")])
    for o in ("theta6", "ee_z"):
        bode(responses, ["a", "b"], output=o, path=tmp_path / f"fresh_{o}.png", title=o)
        assert np.array_equal(
            _pixels(tmp_path / f"b_{o}.png"), _pixels(tmp_path / f"fresh_{o}.png")
        )


@pytest.mark.slow
def test_gif_frames_follow_the_period(tmp_path):
    """The blitted frames show the mode at s cos(2 pi k / n): frame k equals frame n - k
    (the same displacement), frame 0 differs from frame n/2 (opposite displacements)."""
    from PIL import Image, ImageSequence

    from platvib.plot import animate_mode

    path = animate_mode(_box_modes(), 0, tmp_path / "m.gif", frames=8)
    with Image.open(path) as im:
        frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]
    assert len(frames) == 8
    for k in (1, 2, 3):
        assert np.array_equal(frames[k], frames[8 - k])
    assert (frames[0] != frames[4]).any(axis=2).sum() > 100
