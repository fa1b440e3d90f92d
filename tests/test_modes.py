"""Modes: internal consistency (symmetry, mass normalisation, residuals, participation) and
cross-library checks (scipy's generalised eigensolver, python-control's poles and damp())."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from conftest import random_chain

from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes
from platvib.model.spec import load_model

DESIGN_KEYS = {
    "model",
    "variant",
    "gravity",
    "q",
    "input_dof",
    "dof_names",
    "natural_frequencies_hz",
    "damped_frequencies_hz",
    "damping_ratios",
    "mode_shapes",
    "effective_mass_fraction",
    "static_sag_m",
}


def _models():
    paper = load_model("paper")
    tyre = paper.with_isolator(tyre_stiffness=1.0e6, tyre_damping=500.0)
    out = {
        "rigid": linearize(paper, rigid=True),
        "isolated": linearize(paper),
        "isolated-folded": linearize(paper, config="folded"),
        "tyre": linearize(tyre),
        "no-gravity": linearize(paper, gravity=False),
    }
    rng = np.random.default_rng(31)
    spec = random_chain(rng, 5, isolated=True, gravity=0.0)
    out["random"] = linearize(spec, rng.uniform(-1.0, 1.0, size=5) * 0.3)
    return out


MODELS = _models()
NAMES = sorted(MODELS)


@pytest.mark.parametrize("name", NAMES)
def test_matrices_are_symmetric_and_definite(name):
    lin = MODELS[name]
    for mat in (lin.M, lin.K, lin.C, lin.M_full):
        assert np.abs(mat - mat.T).max() <= 1e-14 * np.abs(mat).max()
    assert np.linalg.eigvalsh(lin.M)[0] > 0
    assert np.linalg.eigvalsh(lin.K)[0] > 0  # these configurations are statically stable
    assert np.linalg.eigvalsh(lin.C)[0] >= 0


@pytest.mark.parametrize("name", NAMES)
def test_undamped_modes(name):
    lin = MODELS[name]
    result = modes(lin)
    phi = result.shapes
    assert result.residual() < 1e-11
    np.testing.assert_allclose(phi.T @ lin.M @ phi, np.eye(lin.n), rtol=0, atol=1e-12)
    k_modal = phi.T @ lin.K @ phi
    np.testing.assert_allclose(
        k_modal, np.diag(result.omega**2), rtol=0, atol=1e-11 * result.omega[-1] ** 2
    )
    assert np.all(np.diff(result.omega) > 0)
    w2 = scipy.linalg.eigh(lin.K, lin.M, eigvals_only=True)
    np.testing.assert_allclose(result.omega, np.sqrt(w2), rtol=1e-10)
    # the sign convention: the largest component of each shape is positive
    idx = np.argmax(np.abs(phi), axis=0)
    assert np.all(phi[idx, np.arange(lin.n)] > 0)


@pytest.mark.parametrize("name", NAMES)
def test_damped_modes_equal_python_control_poles(name):
    import control

    lin = MODELS[name]
    result = modes(lin)
    sys = lin.to_control(["ee_z"])
    poles = np.asarray(control.poles(sys))
    upper = poles[poles.imag > 0]
    upper = upper[np.argsort(upper.imag)]
    assert upper.size == lin.n  # all modes underdamped for these models
    np.testing.assert_allclose(result.eigenvalues, upper, rtol=1e-9)
    wn, zeta, _ = control.damp(sys, doprint=False)
    order = np.argsort(wn)[::2]  # conjugate pairs share wn and zeta
    np.testing.assert_allclose(np.sort(np.abs(result.eigenvalues)), wn[order], rtol=1e-9)
    by_wn = np.argsort(np.abs(result.eigenvalues))
    np.testing.assert_allclose(result.damping_ratios[by_wn], zeta[order], rtol=1e-8)
    np.testing.assert_allclose(
        result.damped_frequencies_hz, result.eigenvalues.imag / (2 * np.pi), rtol=1e-15
    )


@pytest.mark.parametrize("name", NAMES)
def test_effective_mass(name):
    """sum_r (phi_r^T m)^2 = m^T M^-1 m for the input column m, and each fraction in [0, 1]."""
    lin = MODELS[name]
    result = modes(lin)
    free = [lin.dof_names.index(n) for n in lin.free_names]
    col = lin.M_full[free, 0]
    np.testing.assert_allclose(
        result.effective_mass.sum(), col @ np.linalg.solve(lin.M, col), rtol=1e-11
    )
    frac = result.effective_mass_fraction
    assert np.all(frac >= 0) and frac.sum() <= 1 + 1e-12


def test_summary_has_the_design_keys():
    import json

    result = modes(MODELS["isolated"])
    doc = result.summary()
    assert DESIGN_KEYS <= set(doc)
    json.dumps(doc, allow_nan=False)
    lin = result.linear
    assert doc["input_dof"] == "z_u" and doc["variant"] == "isolated"
    assert doc["dof_names"] == list(lin.free_names)
    assert len(doc["mode_shapes"]) == lin.n and len(doc["mode_shapes"][0]) == lin.n
    assert len(doc["static_sag_m"]) == 3
    assert doc["residual"] < 1e-11


def test_paper_model_frequencies_move_with_the_isolator():
    """The isolator adds a low platform mode; the arm modes barely move."""
    iso = modes(MODELS["isolated"]).natural_frequencies_hz
    rigid = modes(MODELS["rigid"]).natural_frequencies_hz
    assert iso.size == rigid.size + 1
    assert iso[0] < rigid[0]
    # interlacing (Cauchy): fixing z_s is a rank-one constraint on the isolated model
    assert np.all(iso[:-1] <= rigid * (1 + 1e-12)) and np.all(rigid <= iso[1:] * (1 + 1e-12))


@pytest.mark.parametrize("name", NAMES)
def test_fast_path_equals_the_reference_path(name):
    """modes() (one LAPACK call each: dsygvd, dgeev) against the module's reference path
    (Cholesky + inverse + eigh, eigvals of the reduced first-order matrix)."""
    from platvib.analysis.modes import _reduce, damped_eigenvalues, undamped

    lin = MODELS[name]
    result = modes(lin)
    reduced = _reduce(lin)
    omega, phi = undamped(lin, reduced)
    lam = damped_eigenvalues(lin, reduced)
    np.testing.assert_allclose(result.omega, omega, rtol=1e-10)
    np.testing.assert_allclose(result.shapes, phi, rtol=0, atol=1e-9 * np.abs(phi).max())
    np.testing.assert_allclose(result.eigenvalues, lam, rtol=1e-10)


def test_eigenvalue_selection_rule():
    """The fast selection keeps what _select keeps (upper members of pairs, all real roots,
    near-real pairs as two real roots) and orders by (Im, |lambda|) with near-real roots
    counted as Im = 0 (as the batch engine does; _select orders those by their raw +-1e-13)."""
    from platvib.analysis.modes import _select, _select_fast

    rng = np.random.default_rng(41)
    for _ in range(200):
        pairs = rng.uniform(-50, -0.1, 4) + 1j * rng.uniform(0.5, 300, 4)
        pairs[rng.random(4) < 0.25] = rng.uniform(-50, -0.1) + 1e-13j  # near-real
        reals = rng.uniform(-500, -1, rng.integers(0, 3)) + 0j
        lam = rng.permutation(np.concatenate([pairs, pairs.conj(), reals]))
        fast = _select_fast(lam)
        np.testing.assert_array_equal(np.sort_complex(fast), np.sort_complex(_select(lam)))
        keys = list(zip(fast.imag, np.abs(fast)))
        assert keys == sorted(keys)
        assert np.all(fast.imag >= 0)


def test_overdamped_mode_is_one_entry_paired_with_its_own_roots():
    """An overdamped isolator (zeta = 1.5 on the sprung mass) gives exactly one damped entry
    per mode; its two real roots combine into zeta close to 1.5 (the arm barely changes the
    isolator mode), and the arm modes keep their own light damping."""
    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes
    from platvib.model.spec import load_model

    spec = load_model("paper").with_isolator(damping_ratio=1.5)
    result = modes(linearize(spec))
    n = result.linear.n
    assert result.damped_frequencies_hz.shape == (n,) and result.damping_ratios.shape == (n,)
    assert result.damped_frequencies_hz[0] == 0.0
    assert abs(result.damping_ratios[0] - 1.5) < 0.05
    assert np.all(result.damping_ratios[1:] < 0.2)
    roots = result.eigenvalues[result.eigenvalues.imag == 0].real
    assert roots.size == 2
    assert np.isclose(result.damping_ratios[0], -(roots.sum()) / (2 * np.sqrt(roots.prod())))
    assert np.all(np.diff(result.damped_frequencies_hz) >= 0)


@pytest.mark.parametrize("variant", ["isolated", "rigid", "no-gravity", "tyre", "damping"])
def test_linearize_plan_equals_the_assembly(variant):
    """The per-spec fast path of linearize() gives the assembly's numbers bit for bit."""
    import dataclasses

    from platvib.analysis.linear import _assemble, _partition_heave

    spec = load_model("paper")
    if variant == "rigid":
        spec = spec.rigid()
    elif variant == "no-gravity":
        spec = spec.without_gravity()
    elif variant == "tyre":
        spec = spec.with_isolator(tyre_stiffness=1.0e6, tyre_damping=500.0)
    elif variant == "damping":  # absolute damping on some joints, a ratio on the others
        links = list(spec.links)
        links[1] = dataclasses.replace(links[1], damping=3.0, damping_ratio=None)
        spec = dataclasses.replace(spec, links=tuple(links))
    q = (0.1, -0.7, 1.1, -0.4, 0.9, 0.3)
    fast = linearize(spec, q)
    ref = _partition_heave(_assemble(spec, q))
    for name in ("M", "C", "K", "K_spring", "b_m", "b_c", "b_k", "M_full", "gravity_load"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    for name in ("tool_jacobian", "tool_input", "tool_position"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    assert (fast.free_names, fast.dof_names, fast.input_name, fast.q) == (
        ref.free_names,
        ref.dof_names,
        ref.input_name,
        ref.q,
    )
    # a second call on another spec object with equal contents is not confused with it
    other = dataclasses.replace(spec, name="other")
    assert linearize(other, q).spec.name == "other"
