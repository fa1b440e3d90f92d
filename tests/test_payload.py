"""The payload: merged into the last link, checked against the unloaded arm's Jacobians.

Reference: ``M_loaded = M + m J_c^T J_c + J_w^T I_w J_w`` with ``J_c`` the Jacobian of the
payload's CoM and ``J_w`` the tool's angular Jacobian, both from the unloaded model (the
merge code is not used).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import tomllib

from platvib.analysis.linear import linearize
from platvib.errors import SpecError
from platvib.model.loading import parse_model, resolve_model_path
from platvib.model.multibody import build
from platvib.model.payload import Payload
from platvib.model.spec import load_model

PAYLOAD = Payload(mass=2.5, com=(0.03, -0.02, 0.08), inertia=(0.004, 0.005, 0.003, 1e-4, 0, 0))


def _reference_mass_matrix(spec, q_arm, payload):
    import pinocchio as pin

    rb = build(spec)
    q = rb.q_full(q_arm)
    data = rb.model.createData()
    jac = pin.computeFrameJacobian(rb.model, data, q, rb.tool_frame, pin.LOCAL_WORLD_ALIGNED)
    rot = data.oMf[rb.tool_frame].rotation
    r = rot @ np.array(payload.com)
    jv, jw = jac[:3], jac[3:]
    jc = jv + np.cross(jw.T, r).T  # v_c = v + w x r
    tensor = np.array(
        [
            [payload.inertia[0], payload.inertia[3], payload.inertia[4]],
            [payload.inertia[3], payload.inertia[1], payload.inertia[5]],
            [payload.inertia[4], payload.inertia[5], payload.inertia[2]],
        ]
    )
    iw = rot @ tensor @ rot.T
    return rb.mass_matrix(q) + payload.mass * jc.T @ jc + jw.T @ iw @ jw


@pytest.mark.parametrize("name", ["paper", "ur5"])
def test_loaded_mass_matrix_matches_the_jacobian_reference(name, rng):
    spec = load_model(name)
    loaded = spec.with_payload(PAYLOAD)
    for _ in range(3):
        q = tuple(rng.uniform(-2, 2, len(spec.joints)))
        m = linearize(loaded, q).M_full
        ref = _reference_mass_matrix(spec, q, PAYLOAD)
        assert np.abs(m - ref).max() <= 1e-10 * np.abs(ref).max()


def test_payload_is_replaced_not_added():
    spec = load_model("paper")
    twice = spec.with_payload(Payload(mass=7.0)).with_payload(PAYLOAD)
    once = spec.with_payload(PAYLOAD)
    np.testing.assert_array_equal(linearize(twice).M_full, linearize(once).M_full)
    np.testing.assert_array_equal(linearize(once.with_payload(None)).M_full, linearize(spec).M_full)
    assert once.rigid().with_payload(None).isolator is None  # other transforms kept


def _paper_doc():
    with open(resolve_model_path("paper"), "rb") as fh:
        return tomllib.load(fh)


def test_payload_table_in_a_model_file():
    doc = _paper_doc()
    doc["payload"] = {"mass": 2.5, "com": [0.03, -0.02, 0.08], "inertia": [0.004, 0.005, 0.003]}
    spec = parse_model(doc, source="loaded.toml")
    assert spec.payload.mass == 2.5
    base = load_model("paper")
    assert spec.links[-1].mass == pytest.approx(base.links[-1].mass + 2.5, abs=1e-12)
    for bad, field in (
        ({"mass": -1.0}, "payload.mass"),
        ({"mass": 1.0, "colour": "red"}, "payload.colour"),
        ({"mass": 1.0, "inertia": [1.0, 0.1, 0.1]}, "payload.inertia"),
    ):
        doc["payload"] = bad
        with pytest.raises(SpecError) as err:
            parse_model(doc, source="loaded.toml")
        assert err.value.field == field


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "platvib", *args], capture_output=True, text=True, timeout=120
    )


def test_cli_negative_payload_is_one_line_exit_2(tmp_path):
    doc = tmp_path / "m.toml"
    text = resolve_model_path("paper").read_text() + "\n[payload]\nmass = -2.0\n"
    doc.write_text(text)
    out = _cli("modes", str(doc))
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "payload.mass" in out.stderr
    out = _cli("modes", "--payload=-1")
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "--payload" in out.stderr


@pytest.mark.slow
def test_cli_payload_lowers_the_modes():
    import json

    # without gravity K stays: a heavier M lowers every undamped frequency (interlacing)
    light = json.loads(_cli("modes", "--json", "--no-gravity").stdout)["natural_frequencies_hz"]
    heavy = _cli("modes", "--json", "--no-gravity", "--payload", "5").stdout
    heavy = json.loads(heavy)["natural_frequencies_hz"]
    assert all(h <= lt * (1 + 1e-12) for h, lt in zip(heavy, light))
    assert min(h / lt for h, lt in zip(heavy, light)) < 0.95
