"""``platvib statespace``: A, B, C, D written as .json, .npz, .mat reproduce the FRF.

The frequency response of the written realisation, ``C (j omega I - A)^-1 B + D``, is
compared with :func:`platvib.analysis.frf.frf`, which solves the second-order equations
``(K - omega^2 M + j omega C) q = ...`` directly (a different computation).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.io import loadmat

from platvib.analysis.frf import frequency_grid, frf
from platvib.analysis.linear import linearize
from platvib.cli.main import main
from platvib.model.platform import rocking
from platvib.model.spec import load_model

#: The band of platvib's frequency responses (1-100 Hz), densely and log-spaced. Beyond it the
#: two computations part by round-off (1.5e-12 at 0.1-1000 Hz on the rocking model, where
#: the responses are tiny and mass-dominated).
FREQ = frequency_grid(1.0, 100.0, 400, log=True)


def _frf_of(a, b, c, d, freq):
    """Frequency response of a state-space realisation, shape (outputs, frequencies)."""
    eye = np.eye(a.shape[0])
    cols = [
        c @ np.linalg.solve(2j * np.pi * f * eye - a, b[:, 0]) + d[:, 0] for f in np.asarray(freq)
    ]
    return np.array(cols).T


def _load(path):
    """A, B, C, D and the names from any of the three formats."""
    suffix = path.suffix
    if suffix == ".mat":
        m = loadmat(path)
        names = {
            k: [str(np.asarray(v).ravel()[0]) for v in m[k].ravel()]
            for k in ("states", "inputs", "outputs")
        }
        return m["A"], m["B"], m["C"], m["D"], names
    if suffix == ".npz":
        m = np.load(path)
        names = {k: [str(v) for v in m[k]] for k in ("states", "inputs", "outputs")}
        return m["A"], m["B"], m["C"], m["D"], names
    m = json.loads(path.read_text())
    names = {k: m[k] for k in ("states", "inputs", "outputs")}
    return (np.array(m[k], dtype=float) for k in "ABCD"), names


def _spec(kind):
    spec = load_model("paper")
    if kind == "rigid":
        return spec.rigid()
    if kind == "rocking":
        corners = [(sx * 0.4, sy * 0.3, -0.15) for sx in (1, -1) for sy in (1, -1)]
        return rocking(spec, corners)
    return spec


@pytest.mark.parametrize("kind", ["rigid", "isolated", "rocking"])
def test_mat_reproduces_frf(kind, tmp_path, capsys):
    """The .mat file, read by scipy.io.loadmat, gives platvib's FRF to 1e-12."""
    spec = _spec(kind)
    lin = linearize(spec)
    outputs = list(lin.free_names) + ["ee_x", "ee_y", "ee_z"]
    path = tmp_path / "ss.mat"
    if kind == "rocking":  # no model file for it: the API the command uses
        from platvib.cli.statespace import state_space_document, write_state_space

        write_state_space(state_space_document(lin, outputs), path)
    else:
        argv = ["statespace", "-o", str(path)] + (["--rigid"] if kind == "rigid" else [])
        assert main(argv) == 0
        assert "wrote" in capsys.readouterr().out
    m = loadmat(path)
    a, b, c, d = (m[k] for k in "ABCD")
    n = lin.n
    assert a.shape == (2 * n, 2 * n) and b.shape == (2 * n, 1)
    assert c.shape == (len(outputs), 2 * n) and d.shape == (len(outputs), 1)
    states = [str(v.ravel()[0]) for v in m["states"].ravel()]
    assert states == list(lin.free_names) + [f"{s}_dot" for s in lin.free_names]
    assert [str(v.ravel()[0]) for v in m["outputs"].ravel()] == outputs
    assert [str(v.ravel()[0]) for v in m["inputs"].ravel()] == [lin.input_name]
    want = frf(lin, outputs, FREQ).response
    got = _frf_of(a, b, c, d, FREQ)
    err = np.abs(got - want) / np.maximum(np.abs(want).max(axis=1, keepdims=True), 1e-300)
    assert err.max() < 1e-12, err.max()


def test_three_formats_agree(tmp_path, capsys):
    """.json, .npz and .mat hold the same matrices and names; the suffix picks the format."""
    loaded = {}
    for suffix in (".json", ".npz", ".mat"):
        path = tmp_path / f"ss{suffix}"
        assert main(["statespace", "--outputs", "ee_z,theta2", "-o", str(path)]) == 0
        *mats, names = _load(path)
        if suffix == ".json":
            mats = list(mats[0])
        loaded[suffix] = ([np.asarray(x, dtype=float) for x in mats], names)
    capsys.readouterr()
    ref_mats, ref_names = loaded[".mat"]
    assert ref_names["outputs"] == ["ee_z", "theta2"]
    for mats, names in loaded.values():
        assert names == ref_names
        for x, y in zip(mats, ref_mats):
            np.testing.assert_array_equal(x, y)


def test_bad_suffix_and_output(tmp_path, capsys):
    assert main(["statespace", "-o", str(tmp_path / "ss.txt")]) == 2
    assert ".json, .npz, .mat" in capsys.readouterr().err
    assert main(["statespace", "--outputs", "theta9", "-o", str(tmp_path / "a.mat")]) == 2
    assert "unknown output" in capsys.readouterr().err


# --------------------------------------------------------------------------- closed form

#: A 1-DOF model: a vertical slider of mass m on a spring k (damping ratio zeta) on a rigid
#: platform that moves with the ground (no gravity): base excitation of a mass-spring-damper.
ONE_DOF = """
name = "one"
gravity = 0.0
[platform]
mass = 100.0
inertia = [1.0, 1.0, 1.0]
height = 0.2
[[links]]
name = "slider"
joint = "prismatic"
d = 0.0
a = 0.0
alpha = 0.0
mass = 2.0
com = [0.0, 0.0, 0.0]
inertia = [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]
stiffness = 800.0
damping_ratio = 0.05
"""


@pytest.mark.parametrize("suffix", [".mat", ".npz", ".json"])
def test_one_dof_realisation_is_the_closed_form(suffix, tmp_path, capsys):
    """Each format's A, B, C, D, evaluated here, against the textbook base-excited oscillator:
    relative motion ``q / z = m w^2 / (k - m w^2 + j c w)``, absolute motion (transmissibility)
    ``ee_z / z = (k + j c w) / (k - m w^2 + j c w)`` with ``c = 2 zeta sqrt(k m)``, and the
    poles ``-zeta w_n +- j w_n sqrt(1 - zeta^2)`` (independent of platvib's own frf())."""
    model = tmp_path / "one.toml"
    model.write_text(ONE_DOF)
    path = tmp_path / f"ss{suffix}"
    assert main(["statespace", str(model), "--outputs", "slider,ee_z", "-o", str(path)]) == 0
    capsys.readouterr()
    *mats, names = _load(path)
    a, b, c, d = (np.asarray(x, dtype=float) for x in (mats[0] if suffix == ".json" else mats))
    assert names["outputs"] == ["slider", "ee_z"] and a.shape == (2, 2)
    m, k, zeta = 2.0, 800.0, 0.05
    damping = 2.0 * zeta * np.sqrt(k * m)
    w = 2.0 * np.pi * FREQ
    den = k - m * w**2 + 1j * damping * w
    want = np.array([m * w**2 / den, (k + 1j * damping * w) / den])
    got = _frf_of(a, b, c, d, FREQ)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    wn = np.sqrt(k / m)
    poles = np.sort_complex(np.linalg.eigvals(a))
    want_poles = np.sort_complex(-zeta * wn + np.array([-1j, 1j]) * wn * np.sqrt(1 - zeta**2))
    np.testing.assert_allclose(poles, want_poles, rtol=1e-12)
