"""Ill-conditioned models (issue 14): a right answer against 60-digit arithmetic, or a refusal.

The reference solves the same double-precision matrices (M, K, C of the linear model) in
mpmath at 60 digits: ``L^-1 K L^-T`` by ``eigsy`` for the natural frequencies and the
eigenvalues of ``[[0, I], [-M^-1 K, -M^-1 C]]`` for the damped ones. Nothing of platvib's
solver is used to make it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes, solve_matrices
from platvib.errors import IllConditionedError, UnstableError
from platvib.model.spec import load_model

mp = pytest.importorskip("mpmath")


@pytest.fixture(scope="module")
def paper():
    return load_model("paper")


def _soft(spec, ratio: float, which: int = 0):
    """Link ``which``'s joint stiffness divided by ``ratio`` (stiffness ratio ~ ``ratio``)."""
    links = list(spec.links)
    links[which] = dataclasses.replace(links[which], stiffness=links[which].stiffness / ratio)
    return dataclasses.replace(spec, links=tuple(links))


def _light(spec, ratio: float, which: int = 5):
    """Link ``which``'s mass and inertia divided by ``ratio`` (mass ratio ~ ``ratio``)."""
    links = list(spec.links)
    link = links[which]
    links[which] = dataclasses.replace(
        link, mass=link.mass / ratio, inertia=tuple(x / ratio for x in link.inertia)
    )
    return dataclasses.replace(spec, links=tuple(links))


def _reference(m: np.ndarray, k: np.ndarray, c: np.ndarray):
    """Natural angular frequencies (ascending) and damped eigenvalues with Im > 0 (by Im)."""
    with mp.workdps(60):
        mm, kk, cc = (mp.matrix(x.tolist()) for x in (m, k, c))
        li = mp.inverse(mp.cholesky(mm))
        w2 = mp.eigsy(li * kk * li.T, eigvals_only=True)
        n = m.shape[0]
        mk, mc = mp.inverse(mm) * kk, mp.inverse(mm) * cc
        a = mp.zeros(2 * n, 2 * n)
        for i in range(n):
            a[i, n + i] = 1
            for j in range(n):
                a[n + i, j] = -mk[i, j]
                a[n + i, n + j] = -mc[i, j]
        lam = mp.eig(a, left=False, right=False)
        w2f = sorted(float(x) for x in w2)
        lamf = np.array([complex(x) for x in lam])
    up = lamf[lamf.imag > 0]
    return np.sqrt(np.array(w2f)), up[np.argsort(up.imag)]


def _check(lin, rtol: float = 1e-6) -> float:
    """modes() against the reference: the largest relative error, or a named-ratio refusal."""
    omega_ref, lam_ref = _reference(lin.M, lin.K, lin.C)
    assert omega_ref[0] > 0  # these models are stable: never to be called unstable
    try:
        result = modes(lin)
    except IllConditionedError as exc:
        assert "ill-conditioned" in str(exc) and "ratio 1e" in str(exc)
        return math.nan
    err_w = np.abs(result.omega / omega_ref - 1).max()
    assert result.eigenvalues.size == lam_ref.size  # every mode underdamped, as in 60 digits
    err_l = np.abs(result.eigenvalues / lam_ref - 1).max()
    hz = result.damped_frequencies_hz
    assert np.allclose(hz, lam_ref.imag / (2 * np.pi), rtol=rtol, atol=0)
    assert np.all(np.isfinite(result.damping_ratios))
    assert max(err_w, err_l) < rtol, (err_w, err_l)
    return max(err_w, err_l)


@pytest.mark.parametrize("ratio", [1e8, 1e12, 1e16])
@pytest.mark.parametrize(
    "variant",
    [{"gravity": False}, {}, {"rigid": True}],
    ids=["isolated-no-gravity", "isolated-gravity", "rigid-gravity"],
)
@pytest.mark.slow
def test_soft_joint_stiffness_ratio(paper, ratio, variant):
    """theta1's stiffness 1e4/ratio against 1e4 N m/rad elsewhere (the issue's 1e-12 at 1e16)."""
    lin = linearize(_soft(paper, ratio), **variant)
    assert _check(lin) < 1e-6  # answered (not refused) and right


@pytest.mark.parametrize("ratio", [1e8, 1e12, 1e16])
def test_light_links_mass_ratio(paper, ratio):
    """The wrist links 1/ratio of their mass: damped frequencies right, never 'unstable'."""
    spec = _light(_light(_light(paper, ratio, 3), ratio, 4), ratio, 5)
    assert _check(linearize(spec)) < 1e-6


def test_soft_isolator(paper):
    """An isolator of 1e-12 N/m: a 1e-8 Hz mode, right, not a ZeroDivisionError."""
    lin = linearize(paper.with_isolator(stiffness=1e-12))
    assert _check(lin) < 1e-6


def test_positive_definite_k_is_never_unstable(paper):
    """K positive diagonal (no gravity), theta1 at 1e-12 N m/rad: answered, not 'unstable'."""
    lin = linearize(_soft(paper, 1e16), gravity=False)
    assert np.all(np.diag(lin.K) > 0)
    assert np.count_nonzero(lin.K - np.diag(np.diag(lin.K))) == 0
    result = modes(lin)
    assert result.natural_frequencies_hz[0] > 0


def test_beyond_double_precision_is_refused(paper):
    """A soft joint AND a near-massless link: the normal modes lie 1e16 from both ends."""
    spec = _soft(_light(paper, 1e16, 5), 1e16, 0)
    with pytest.raises(IllConditionedError, match=r"ill-conditioned: .*ratio 1e\d+"):
        modes(linearize(spec))


def test_singular_mass_matrix_is_refused():
    """A DOF that moves no mass (massless coaxial links): one line, not a LinAlgError."""
    m = np.diag([1.0, 2.0, 0.0])
    m[2, 2] = 0.0
    k = np.diag([1.0, 2.0, 3.0])
    with pytest.raises(IllConditionedError, match="mass matrix is singular"):
        solve_matrices(m, c=np.zeros((3, 3)), k=k, names=("a", "b", "c"))
    # two DOFs that move the same inertia: singular, not by its diagonal
    m = np.array([[1.0, 1.0], [1.0, 1.0]])
    with pytest.raises(IllConditionedError, match="ratio"):
        solve_matrices(m, c=np.zeros((2, 2)), k=np.eye(2), names=("a", "b"))


def test_resolved_negative_stiffness_is_unstable():
    """A clearly negative eigenvalue is still 'unstable' (the wide path keeps that verdict)."""
    m = np.eye(3)
    k = np.diag([-1.0, 1e9, 2e9])
    with pytest.raises(UnstableError, match="statically unstable"):
        solve_matrices(m, c=np.zeros((3, 3)), k=k)


def test_well_conditioned_models_are_untouched(paper):
    """The built-in model takes the direct path and keeps its residual at machine precision."""
    lin = linearize(paper)
    result = modes(lin)
    assert not solve_matrices(lin.M, c=lin.C, k=lin.K)[3]
    assert result.residual() < 1e-12
    assert _check(lin, rtol=1e-12) < 1e-12


@pytest.mark.parametrize("case", ["soft-isolator", "soft-joint-no-gravity"])
def test_sweep_rows_of_wide_spectra(paper, case):
    """The batch engine: no NaN row, no ZeroDivisionError, each row equal to modes()."""
    from platvib.analysis.batch import BatchEngine

    spec = (
        paper.with_isolator(stiffness=1e-12)
        if case == "soft-isolator"
        else _soft(paper, 1e16).without_gravity()
    )
    q = np.random.default_rng(3).uniform(-1.0, 1.0, (4, 6))
    table = BatchEngine(spec).frame(q, fields=("f", "zeta"))
    assert not table.isna().any().any()
    for row in range(q.shape[0]):
        result = modes(linearize(spec, q[row]))
        f = table.loc[row, [f"f{r + 1}_hz" for r in range(result.linear.n)]].to_numpy(float)
        z = table.loc[row, [f"zeta{r + 1}" for r in range(result.linear.n)]].to_numpy(float)
        np.testing.assert_allclose(f, result.natural_frequencies_hz, rtol=1e-9, atol=0)
        np.testing.assert_allclose(z, result.damping_ratios, rtol=1e-9, atol=0)
