"""Gravity: the generalised gravity g(q) and the gravity stiffness dg/dq of the linear model.

- g(q) is gravity times the z_s column of M(q): V = sum m_i g z_Ci and, the platform DOF
  being a vertical slide without rotation, M[z_s, j] = sum m_i dz_Ci/dq_j.
- The gravity stiffness (Pinocchio's ``computeGeneralizedGravityDerivatives``) equals
  central finite differences of g(q) (RigidBodyModel.gravity). With step h the central
  difference errs by h^2/6 |g'''| (truncation) plus about eps |g| / h (round-off); g is
  made of sines and cosines of the angles with lever arms below 2 m, so |g'''| is a few
  |g|_max, and with h = 1e-5 both terms are below 1e-10 |g|_max. The test allows
  1e-8 |g|_max: a factor of 100 above the error budget, 1e6 below an O(1) mistake.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_chain

from platvib.analysis.linear import linearize
from platvib.model.multibody import build
from platvib.model.spec import load_model

STEP = 1e-5
FD_TOL = 1e-8


def central_difference(rb, q):
    n = q.size
    jac = np.zeros((n, n))
    for j in range(n):
        dq = np.zeros(n)
        dq[j] = STEP
        jac[:, j] = (rb.gravity(q + dq) - rb.gravity(q - dq)) / (2 * STEP)
    return jac


def _cases():
    paper = load_model("paper")
    cases = []
    for config in ("default", "home", "folded"):
        for spec in (paper, paper.rigid()):
            cases.append(
                (f"paper-{spec.variant}-{config}", spec, np.array(spec.configuration(config)))
            )
    for seed, n_links, isolated in [(21, 4, False), (22, 6, True), (23, 7, False)]:
        rng = np.random.default_rng(seed)
        spec = random_chain(rng, n_links, isolated=isolated, prismatic_share=0.4)
        for k in range(3):
            lo = np.array([-np.pi if link.joint == "revolute" else -0.3 for link in spec.links])
            cases.append((f"random{seed}-{k}", spec, rng.uniform(lo, -lo)))
    return cases


CASES = _cases()


@pytest.mark.parametrize(("label", "spec", "q_arm"), CASES, ids=[c[0] for c in CASES])
def test_gravity_stiffness_equals_finite_differences(label, spec, q_arm):
    rb = build(spec)
    q = rb.q_full(q_arm)
    g_max = np.abs(rb.gravity(q)).max()
    fd = central_difference(rb, q)
    analytic = rb.gravity_derivative(q)
    assert np.abs(analytic - fd).max() <= FD_TOL * g_max
    # dg/dq is the Hessian of the potential: symmetric before symmetrisation, too
    assert np.abs(fd - fd.T).max() <= FD_TOL * g_max
    # the linear model carries exactly this term on top of the springs
    lin = linearize(spec, q_arm)
    free = [lin.dof_names.index(n) for n in lin.free_names]
    assert np.abs((lin.K - lin.K_spring) - fd[np.ix_(free, free)]).max() <= FD_TOL * g_max


@pytest.mark.parametrize(("label", "spec", "q_arm"), CASES, ids=[c[0] for c in CASES])
def test_gravity_is_gravity_times_the_vertical_column_of_m(label, spec, q_arm):
    rb = build(spec)
    q = rb.q_full(q_arm)
    g = rb.gravity(q)
    column = rb.mass_matrix(q)[:, 0]  # z_u or z_s: the vertical slide nearest the ground
    np.testing.assert_allclose(g, spec.gravity * column, rtol=0, atol=1e-12 * np.abs(g).max())
    lin = linearize(spec, q_arm)
    free = [lin.dof_names.index(n) for n in lin.free_names]
    np.testing.assert_allclose(lin.gravity_load, g[free], rtol=0, atol=1e-12 * np.abs(g).max())


def test_no_gravity_means_no_gravity_terms():
    spec = load_model("paper")
    lin = linearize(spec, gravity=False)
    assert lin.spec.gravity == 0.0 and not lin.gravity
    np.testing.assert_array_equal(lin.K, lin.K_spring)
    np.testing.assert_array_equal(lin.gravity_load, np.zeros(lin.n))
    assert np.all(lin.K_spring == np.diag(np.diag(lin.K_spring)))
