"""The single-configuration fast path (issue 16 item 6) against the reference path.

``linearize`` on a heave platform runs a per-spec plan; ``modes`` solves the damped problem
in scaled modal coordinates with Eigen's real Schur decomposition and builds its results
without the dataclass constructors. Here each is compared with the path it replaced: the
assembly (``_assemble`` + ``_partition_*``, bit for bit) and the former solve (LAPACK
``dgeev`` of the unscaled modal matrix ``[[0, I], [-W, -Ct]]``, the selection rule of
``_select``), to 1e-12, on random D-H chains (rigid, isolated, tyre; gravity on and off,
light to heavy damping) and on rocking platforms.

(The compiled kernel of ``modes`` and its tests were removed in issue 23: it bought about
1.7x on one configuration and nothing on the sweeps, see the README's benchmarks.)
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.linalg import lapack
from test_batch import random_chain  # the test directory is on the path (pytest's rootdir)
from test_rocking import rocking_paper

from platvib.analysis import modes as modes_module
from platvib.analysis.linear import LinearModel, _assemble, _partition_heave, linearize
from platvib.analysis.modes import Modes, _select, damped_modes, modes
from platvib.analysis.statespace import first_order
from platvib.model.spec import load_model

RTOL = 1e-12


def reference_modes(lin: LinearModel) -> tuple[np.ndarray, ...]:
    """The former solve: dsygvd, the largest component positive, ``dgeev`` of the modal
    first-order matrix, ``_select``; damped frequencies and ratios from the upper roots (or
    :func:`damped_modes` when a mode is overdamped)."""
    w2, phi, info = lapack.dsygvd(lin.K, lin.M)
    assert info == 0
    idx = np.argmax(np.abs(phi), axis=0)
    phi = phi * np.sign(phi[idx, np.arange(phi.shape[1])])
    ct = phi.T @ lin.C @ phi
    a = first_order(None, ct, np.diag(w2))
    wr, wi, _, _, info = lapack.dgeev(a, compute_vl=0, compute_vr=0)
    assert info == 0
    lam = _select(wr + 1j * wi)
    if np.any(lam.imag == 0):
        hz, zeta = damped_modes(first_order(None, ct, np.diag(w2)))
    else:
        hz, zeta = lam.imag / (2 * np.pi), -lam.real / np.abs(lam)
    return np.sqrt(w2), phi, lam, hz, zeta


def assert_same_modes(res: Modes, lin: LinearModel) -> None:
    omega, phi, lam, hz, zeta = reference_modes(lin)
    np.testing.assert_allclose(res.omega, omega, rtol=RTOL, atol=0)
    scale = np.abs(phi).max(axis=0)
    np.testing.assert_allclose(res.shapes / scale, phi / scale, rtol=0, atol=RTOL)
    assert res.eigenvalues.shape == lam.shape
    np.testing.assert_allclose(res.eigenvalues, lam, rtol=RTOL, atol=0)
    np.testing.assert_allclose(res.damped_frequencies_hz, hz, rtol=RTOL, atol=0)
    np.testing.assert_allclose(res.damping_ratios, zeta, rtol=RTOL, atol=0)
    col = lin.M_full[[lin.dof_names.index(n) for n in lin.free_names], 0]
    np.testing.assert_allclose(res.participation, phi.T @ col, rtol=1e-9, atol=1e-12)
    assert res.total_mass == lin.M_full[0, 0]
    # every field set, as the constructor sets them
    assert set(vars(res)) == {f.name for f in dataclasses.fields(Modes)}


def assert_same_linear(lin: LinearModel, ref: LinearModel) -> None:
    for f in dataclasses.fields(LinearModel):
        a, b = getattr(lin, f.name), getattr(ref, f.name)
        if f.name == "_cache":
            assert a == {} and a is not b
        elif isinstance(b, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert a == b, f.name
    assert set(vars(lin)) == set(vars(ref))


def random_poses(rng, spec, count: int) -> list[tuple[float, ...]]:
    return [
        tuple(
            float(rng.uniform(-0.2, 0.2) if link.joint == "prismatic" else rng.uniform(-3, 3))
            for link in spec.links
        )
        for _ in range(count)
    ]


def chain_cases(rng, trials: int, variants: tuple[str, ...], gravity: bool = True, zeta=None):
    """``(spec, q, lin, modes(lin))`` of random D-H chains (``variants[trial % len]``), 3 poses
    each; a statically unstable pose is skipped. Damping ratios ``zeta`` or, alternately,
    light and heavy."""
    for trial in range(trials):
        variant = variants[trial % len(variants)]
        spec = random_chain(
            rng,
            int(rng.integers(2, 8)),
            isolator=variant != "rigid",
            tyre=variant == "tyre",
            gravity=9.81 if gravity else 0.0,
            zeta=zeta or ((0.01, 0.6) if trial % 2 else (0.01, 0.1)),
            stiffness=(3e3, 9e4),
        )
        for q in random_poses(rng, spec, 3):
            try:
                lin = linearize(spec, q)
                res = modes(lin)
            except Exception as exc:  # a random pose may be statically unstable: skip it
                assert "unstable" in str(exc) or "ill-conditioned" in str(exc), exc
                continue
            yield spec, q, lin, res


@pytest.mark.parametrize("variant", ["rigid", "isolated", "tyre"])
@pytest.mark.parametrize("gravity", [True, False])
def test_random_chains_match_the_reference(variant, gravity):
    rng = np.random.default_rng(16_06 + 7 * (variant == "isolated") + 13 * gravity)
    checked = 0
    for spec, q, lin, res in chain_cases(rng, 6, (variant,), gravity):
        assert_same_linear(lin, _partition_heave(_assemble(spec, q)))
        assert_same_modes(res, lin)
        checked += 1
    assert checked >= 12


@pytest.mark.parametrize("tyre", [None, 6e5])
def test_rocking_platforms_match_the_reference(tyre):
    spec = rocking_paper(tyre=tyre)
    rng = np.random.default_rng(1616)
    for q in random_poses(rng, spec, 3):
        assert_same_modes(modes(linearize(spec, q)), linearize(spec, q))


@pytest.mark.parametrize("variant", ["rigid", "isolated", "no-gravity"])
def test_paper_model_matches_the_reference(variant):
    spec = load_model("paper")
    lin = linearize(spec, rigid=variant == "rigid", gravity=variant != "no-gravity")
    assert_same_modes(modes(lin), lin)
    # repeated calls give fresh, equal results (the workspace is reused, the results not)
    again = modes(lin)
    for name in ("omega", "shapes", "eigenvalues", "damped_frequencies_hz", "damping_ratios"):
        a, b = getattr(modes(lin), name), getattr(again, name)
        np.testing.assert_array_equal(a, b)
        assert not np.shares_memory(a, b)


def test_an_overdamped_mode_takes_the_general_path():
    """A joint damped far beyond critical: two real roots, paired as before."""
    spec = load_model("paper")
    links = list(spec.links)
    links[5] = dataclasses.replace(links[5], damping_ratio=4.0)
    spec = dataclasses.replace(spec, links=tuple(links))
    lin = linearize(spec)
    res = modes(lin)
    assert np.any(res.eigenvalues.imag == 0) and np.any(res.damping_ratios > 1)
    assert_same_modes(res, lin)


def test_threads_get_their_own_workspace():
    """Each thread fills its own first-order matrix: a worker thread never uses the main
    thread's workspace (which ``modes`` of the same size filled first), and answers as it
    does."""
    import threading
    from concurrent.futures import ThreadPoolExecutor

    lin = linearize(load_model("paper"))
    expected = modes(lin).eigenvalues
    main_work = modes_module._WORK.get(lin.M.shape[0])
    assert main_work is not None
    users = []

    class Spy:  # the main workspace's solver, noting which thread computes with it
        def __init__(self, solver):
            self.solver = solver

        def compute(self, *args):
            users.append(threading.current_thread() is threading.main_thread())
            return self.solver.compute(*args)

        def __getattr__(self, name):
            return getattr(self.solver, name)

    solver, main_work.solver = main_work.solver, Spy(main_work.solver)
    try:
        with ThreadPoolExecutor(2) as pool:
            for lam in pool.map(lambda _: modes(lin).eigenvalues, range(8)):
                np.testing.assert_array_equal(lam, expected)
        np.testing.assert_array_equal(modes(lin).eigenvalues, expected)  # the main thread's
    finally:
        main_work.solver = solver
    assert users == [True]  # the main thread's one call only


def test_deferred_fields_are_computed_for_their_own_configuration():
    """linearize() leaves the input vectors, gravity load and tool terms to first access;
    they are those of the model's own pose even after other poses reused Pinocchio's data."""
    from platvib.analysis.linear import _DEFERRED

    spec = load_model("paper")
    q1, q2 = (0.1, -0.7, 1.1, -0.4, 0.9, 0.3), (1.0, 0.2, -0.5, 0.8, -1.2, 2.0)
    first = linearize(spec, q1)
    assert _DEFERRED.isdisjoint(vars(first)) and "_lazy" in vars(first)
    modes(linearize(spec, q2))  # another pose through the same Pinocchio data
    assert_same_linear(first, _partition_heave(_assemble(spec, q1)))
    assert "_lazy" not in vars(first)
    # replace() and copies see every field; unknown attributes stay unknown
    fresh = linearize(spec, q1)
    other = dataclasses.replace(fresh, K=2 * fresh.K)
    np.testing.assert_array_equal(other.tool_jacobian, first.tool_jacobian)
    assert not hasattr(linearize(spec, q1), "no_such_field")
    res = modes(linearize(spec, q1))
    assert "participation" not in vars(res)
    np.testing.assert_array_equal(res.effective_mass, modes(first).effective_mass)
    with pytest.raises(AttributeError):
        res.no_such_field  # noqa: B018


def test_fields_left_to_first_read_are_the_same_in_any_order_and_from_many_threads():
    """modes() leaves the shapes' sign rule and the damped fields to first read: read in
    any order, or by eight threads at once from the same fresh results, they are the
    values the general path (solve_matrices and its sign rule) gives."""
    from concurrent.futures import ThreadPoolExecutor

    spec = load_model("paper")
    rng = np.random.default_rng(41)
    lins = [linearize(spec, tuple(q)) for q in rng.uniform(-1.0, 1.0, (12, 6))]
    want = []
    for lin in lins:
        omega, phi, lam, _ = modes_module.solve_matrices(lin.M, c=lin.C, k=lin.K)
        want.append((phi, lam))
    for order in (("shapes", "eigenvalues"), ("participation", "damping_ratios")):
        for lin, (phi, lam) in zip(lins, want):
            res = modes(lin)
            for name in order:
                getattr(res, name)
            np.testing.assert_array_equal(res.shapes, phi)
            np.testing.assert_array_equal(res.eigenvalues, lam)
    fresh = [modes(lin) for lin in lins] * 4  # each result read by several threads

    def read(res):
        return res.shapes.copy(), res.eigenvalues.copy(), res.damping_ratios.copy()

    with ThreadPoolExecutor(8) as pool:
        got = list(pool.map(read, fresh))
    for (phi, lam), (shapes, eig, zeta) in zip(want * 4, got):
        np.testing.assert_array_equal(shapes, phi)
        np.testing.assert_array_equal(eig, lam)
        np.testing.assert_allclose(zeta, -lam.real / np.abs(lam), rtol=1e-15)


def test_copies_and_pickles_carry_every_field():
    import copy
    import pickle

    lin = linearize(load_model("paper"))
    for other in (copy.deepcopy(lin), pickle.loads(pickle.dumps(lin))):
        assert "_lazy" not in vars(other)
        np.testing.assert_array_equal(other.tool_jacobian, lin.tool_jacobian)


# ------------------------------------------------------------------ cheap parameter updates


def assert_close_linear(lin: LinearModel, ref: LinearModel) -> None:
    """Every field of two linear models equal (arrays to 1e-12 of their largest entry)."""
    for f in dataclasses.fields(LinearModel):
        a, b = getattr(lin, f.name), getattr(ref, f.name)
        if f.name == "_cache":
            continue
        if isinstance(b, np.ndarray):
            scale = max(float(np.abs(b).max()), 1e-300) if b.size else 1.0
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale, err_msg=f.name)
        elif f.name != "spec":
            assert a == b, f.name


@pytest.mark.parametrize(
    "changes",
    [{"stiffness": 3.1e5}, {"damping_ratio": 0.42}, {"damping": 950.0}, {"stiffness": 9e4,
     "damping_ratio": 0.05}],
)  # fmt: skip
@pytest.mark.parametrize("gravity", [True, False])
def test_with_isolator_is_the_new_model_linearised(changes, gravity):
    spec = load_model("paper")
    q = (0.3, -0.9, 1.2, 0.4, -0.6, 0.2)
    lin = linearize(spec, q, gravity=gravity)
    new = lin.with_isolator(**changes)
    ref = linearize(spec.with_isolator(**changes), q, gravity=gravity)
    assert new.spec.isolator == ref.spec.isolator
    assert_close_linear(new, ref)
    np.testing.assert_allclose(modes(new).omega, modes(ref).omega, rtol=1e-12)
    np.testing.assert_array_equal(new.M, lin.M)  # the mass matrix is reused
    assert lin.spec.isolator == spec.isolator  # the original is unchanged


def test_with_isolator_on_a_rocking_platform_linearises_again():
    spec = rocking_paper(tyre=None)
    q = spec.configuration(None)
    lin = linearize(spec, q)
    new = lin.with_isolator(stiffness=2.0 * spec.isolator.stiffness)
    assert_close_linear(
        new, linearize(spec.with_isolator(stiffness=2.0 * spec.isolator.stiffness), q)
    )


def test_with_joint_stiffness_is_the_new_model_linearised():
    spec = load_model("paper")
    q = (1.0, 0.2, -0.5, 0.8, -1.2, 2.0)
    change = {spec.joint_names[1]: 5.5e4, spec.joint_names[4]: 2.0e3}
    lin = linearize(spec, q)
    new = lin.with_joint_stiffness(change)
    joints = [
        dataclasses.replace(j, stiffness=change[j.name]) if j.name in change else j
        for j in spec.joints
    ]
    ref = linearize(dataclasses.replace(spec, links=tuple(joints)), q)
    assert_close_linear(new, ref)
    assert spec.joints[1].damping_ratio is not None and new.C[2, 2] != lin.C[2, 2]  # the rule
    with pytest.raises(Exception, match="unknown joints"):
        lin.with_joint_stiffness({"no_such_joint": 1.0})


@pytest.mark.parametrize("variant", ["rigid", "isolated", "tyre"])
def test_springs_and_dampers_are_the_files(variant):
    """The diagonal of K_spring and C, written out from the file (independent of
    model/damping.py's spring_table, which both linearisation paths use)."""
    rng = np.random.default_rng(23_23 + len(variant))
    spec = random_chain(
        rng, 4, isolator=variant != "rigid", tyre=variant == "tyre", zeta=(0.05, 0.4)
    )
    lin = linearize(spec, random_poses(rng, spec, 1)[0])
    k_diag, c_diag = np.diag(lin.K_spring), np.diag(lin.C)
    m_all = lin.M_full
    expect = {}
    for joint in spec.joints:
        expect[joint.name] = (joint.stiffness, joint.damping, joint.damping_ratio)
    if spec.isolator is not None:
        iso = spec.isolator
        expect["z_s"] = (iso.stiffness, iso.damping, iso.damping_ratio)
        if iso.has_tyre:
            expect["z_u"] = (iso.tyre_stiffness, iso.tyre_damping, None)
    assert set(expect) == set(lin.free_names)
    for name, (k, c, zeta) in expect.items():
        j, i = lin.free_names.index(name), lin.dof_names.index(name)
        assert k_diag[j] == k
        want = c if c is not None else 2.0 * zeta * (k * m_all[i, i]) ** 0.5
        assert c_diag[j] == pytest.approx(want, rel=1e-14), name
    assert np.count_nonzero(lin.C - np.diag(c_diag)) == 0


# ------------------------------------------------------------------ the straight line of modes


def assert_straight_is_solve(lin: LinearModel) -> bool:
    """``_straight`` answers exactly where ``_solve`` takes its common case (every upper root
    complex, a narrow spectrum: ``mag`` not None), with the same bits; elsewhere it declines.
    Returns whether it answered."""
    m, k, c = lin.M, lin.K, lin.C
    fast = modes_module._straight(m, k, c)
    w2, phi, lam, zeta, wide = modes_module._solve(m, k, c, lin.free_names, None, lin.gravity)
    assert (fast is None) == (zeta is None)
    if fast is None:
        return False
    got = (*fast[:2], *modes_module._damped_fields(*fast[2]))  # as Modes reads them
    expected = (np.sqrt(w2), phi, lam, lam.imag / modes_module.TWO_PI, zeta)
    for a, b in zip(got, expected, strict=True):
        np.testing.assert_array_equal(a, b)
    return True


def test_the_straight_line_is_the_common_case_of_solve():
    """Random chains (light to heavy damping, overdamped modes among them), the paper model,
    an overdamped joint and wide spectra (a soft joint, a light link): the straight line of
    ``modes`` answers bit for bit as ``_solve`` where it answers, and declines exactly where
    ``_solve`` leaves its common case."""
    rng = np.random.default_rng(2323)
    answered = declined = 0
    variants = ("rigid", "isolated", "tyre")
    for zeta in (None, (0.5, 3.0)):  # light and heavy, then often overdamped
        for _, _, lin, _ in chain_cases(rng, 9, variants, zeta=zeta):
            ok = assert_straight_is_solve(lin)
            answered, declined = answered + ok, declined + (not ok)
    spec = load_model("paper")
    links = list(spec.links)
    over = dataclasses.replace(links[5], damping_ratio=4.0)
    soft = dataclasses.replace(links[0], stiffness=links[0].stiffness * 1e-8)
    for case in (spec, dataclasses.replace(spec, links=tuple(links[:5] + [over]))):
        answered += assert_straight_is_solve(linearize(case))
    lin = linearize(dataclasses.replace(spec, links=(soft, *links[1:])), gravity=False)
    assert not assert_straight_is_solve(lin)  # a wide spectrum: conditioning's path
    assert answered >= 10 and declined >= 3, (answered, declined)


def test_joint_values_are_checked_as_the_spec_checks_them():
    """linearize's own check of explicit joint values and its lookup of named ones give what
    ``spec.configuration`` gives, values and errors alike (a sum of finite values that
    overflows is still finite values)."""
    from platvib.analysis.linear import _q_arm

    spec = load_model("paper")
    big = (1e308,) * 6
    cases = [
        (None, None), (None, "folded"), (None, "nope"), ((0.1,) * 6, None), ([1, 2, 3, 4, 5, 6],
        None), (np.arange(6.0), None), ((1.0, 2.0), None), ((0.0,) * 5 + (np.nan,), None),
        ((0.0,) * 5 + (np.inf,), None), (big, None), ("abcdef", None),
    ]  # fmt: skip
    for q, config in cases:
        try:
            want = spec.configuration(config, q)
        except Exception as exc:  # the same error, same message
            with pytest.raises(type(exc)) as got:
                _q_arm(spec, q, config)
            assert str(got.value) == str(exc)
        else:
            assert _q_arm(spec, q, config) == want
    assert _q_arm(spec, (x for x in big), None) == big  # an iterator is read once
