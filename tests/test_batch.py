"""The vectorised batch engine: closed-form cases, then row-for-row agreement with Pinocchio.

Every row of :class:`platvib.analysis.batch.BatchEngine` must equal what the Pinocchio path
(``modes(linearize(spec, q))``, ``frf(...).peak()`` and
``static_sag``) gives for that configuration, to 1e-9.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from platvib.analysis.batch import FIELDS, BatchEngine, column_names, is_dh_arm, parse_fields
from platvib.analysis.batch_fallback import fallback_evaluate
from platvib.analysis.frf import frf
from platvib.analysis.linear import linearize, linearize_stack
from platvib.analysis.modes import modes, static_sag
from platvib.errors import ArgumentError, ConfigurationError, UnstableError
from platvib.model.spec import Isolator, Link, ModelSpec, Platform, load_model

RTOL = 1e-9  # relative, on frequencies, peaks and sag
ATOL = 1e-9  # absolute, on dimensionless damping ratios and mass fractions (<= 1)


def reference_rows(spec: ModelSpec, q: np.ndarray, frequency_hz: np.ndarray) -> dict:
    """The columns computed one configuration at a time on the Pinocchio path."""
    n = len(spec.free_dof_names())
    cols = {c: np.full(len(q), np.nan) for c in column_names(spec, FIELDS)}
    for row, qi in enumerate(q):
        lin = linearize(spec, list(qi))
        for i, name in enumerate(spec.joint_names):
            cols[name][row] = qi[i]
        cols["sag_m"][row] = np.linalg.norm(static_sag(lin))
        try:
            res = modes(lin)
        except UnstableError:
            continue
        for r in range(n):
            cols[f"f{r + 1}_hz"][row] = res.natural_frequencies_hz[r]
            cols[f"zeta{r + 1}"][row] = res.damping_ratios[r]
            cols[f"mass_frac{r + 1}"][row] = res.effective_mass_fraction[r]
        peak = frf(lin, "ee_z", frequency_hz).peak_info()
        cols["peak_ee_z"][row], cols["peak_ee_z_hz"][row] = peak.magnitude, peak.frequency_hz
        cols["peak_ee_z_at_edge"][row] = float(peak.at_band_edge)
    return cols


def assert_rows_equal(got: dict, want: dict) -> None:
    assert list(got) == list(want)
    for name, expected in want.items():
        value = got[name]
        assert np.array_equal(np.isnan(value), np.isnan(expected)), name
        ok = ~np.isnan(expected)
        if name.startswith(("zeta", "mass_frac")):
            np.testing.assert_allclose(value[ok], expected[ok], rtol=0, atol=ATOL, err_msg=name)
        else:
            np.testing.assert_allclose(value[ok], expected[ok], rtol=RTOL, atol=0, err_msg=name)


# --------------------------------------------------------------------------- closed form


def slider_model(gravity: float = 9.81) -> ModelSpec:
    """Rigid platform carrying one vertical prismatic joint: a base-excited oscillator."""
    link = Link(
        name="d1",
        joint="prismatic",
        theta=0.0,
        d=0.1,
        a=0.0,
        alpha=0.0,
        mass=2.0,
        com=(0.0, 0.0, 0.0),
        inertia=(0.01, 0.01, 0.01, 0.0, 0.0, 0.0),
        stiffness=8000.0,
        damping_ratio=0.05,
    )
    platform = Platform(mass=50.0, inertia=(1.0, 1.0, 1.0, 0.0, 0.0, 0.0), height=0.2)
    return ModelSpec(
        name="slider",
        description="",
        gravity=gravity,
        platform=platform,
        isolator=None,
        links=(link,),
    )


def test_single_oscillator_closed_form():
    spec = slider_model()
    m, k, zeta, m_p = 2.0, 8000.0, 0.05, 50.0
    grid = np.linspace(1.0, 20.0, 400)
    engine = BatchEngine(spec, grid)
    out = engine.evaluate(np.array([[0.0], [0.03]]))
    omega_n = math.sqrt(k / m)
    np.testing.assert_allclose(out["f1_hz"], omega_n / (2 * math.pi), rtol=1e-13)
    np.testing.assert_allclose(out["zeta1"], zeta, rtol=1e-12)
    np.testing.assert_allclose(out["mass_frac1"], m / (m_p + m), rtol=1e-12)
    np.testing.assert_allclose(out["sag_m"], m * 9.81 / k, rtol=1e-12)
    # absolute transmissibility of a base-excited oscillator: (k + i w c) / (k - w^2 m + i w c)
    c = 2 * zeta * math.sqrt(k * m)
    w = 2 * math.pi * grid
    trans = np.abs((k + 1j * w * c) / (k - w**2 * m + 1j * w * c))
    # the true maximum (closed form), not the grid's largest sample (which is below it)
    t_max, f_max = transmissibility_peak(k, m, zeta)
    assert t_max > trans.max() * (1 + 1e-5)
    np.testing.assert_allclose(out["peak_ee_z"], t_max, rtol=1e-11)
    np.testing.assert_allclose(out["peak_ee_z_hz"], f_max, rtol=1e-9)
    assert np.all(out["peak_ee_z_at_edge"] == 0.0)


def transmissibility_peak(k: float, m: float, zeta: float) -> tuple[float, float]:
    """Maximum of the absolute transmissibility of a base-excited oscillator and its frequency.

    ``T^2 = (1 + (2 zeta r)^2) / ((1 - r^2)^2 + (2 zeta r)^2)`` is largest at
    ``r^2 = (sqrt(1 + 8 zeta^2) - 1) / (4 zeta^2)``.
    """
    r2 = (math.sqrt(1 + 8 * zeta**2) - 1) / (4 * zeta**2)
    t2 = (1 + 4 * zeta**2 * r2) / ((1 - r2) ** 2 + 4 * zeta**2 * r2)
    return math.sqrt(t2), math.sqrt(r2 * k / m) / (2 * math.pi)


def test_no_gravity_no_sag():
    out = BatchEngine(slider_model(gravity=0.0)).evaluate(np.zeros((2, 1)), ("sag", "f"))
    assert np.all(out["sag_m"] == 0.0)
    np.testing.assert_allclose(out["f1_hz"], math.sqrt(8000.0 / 2.0) / (2 * math.pi), rtol=1e-13)


# --------------------------------------------------------------------------- built-in model


@pytest.mark.parametrize("rigid", [True, False])
@pytest.mark.parametrize("gravity", [True, False])
def test_paper_model_rows_equal_pinocchio(rigid, gravity):
    spec = load_model("paper")
    spec = spec.rigid() if rigid else spec
    spec = spec if gravity else spec.without_gravity()
    rng = np.random.default_rng(7 + 2 * rigid + gravity)
    q = rng.uniform(-math.pi, math.pi, (10, 6))
    engine = BatchEngine(spec)
    assert engine.vectorised
    assert_rows_equal(engine.evaluate(q), reference_rows(spec, q, engine.frequency_hz))


def test_overdamped_isolator_rows_equal_pinocchio():
    """An overdamped isolator mode gives one entry (zeta > 1), as platvib.analysis.modes does."""
    spec = load_model("paper").with_isolator(damping_ratio=1.5)
    q = np.random.default_rng(11).uniform(-math.pi, math.pi, (6, 6))
    out = BatchEngine(spec).evaluate(q, ("zeta",))
    for i in range(q.shape[0]):
        ref = modes(linearize(spec, q[i])).damping_ratios
        assert ref.size == 7 and ref[0] > 1.0
        np.testing.assert_allclose([out[f"zeta{r + 1}"][i] for r in range(7)], ref, rtol=1e-9)


def test_matrices_equal_pinocchio():
    spec = load_model("paper")
    q = np.random.default_rng(3).uniform(-math.pi, math.pi, (6, 6))
    fast = BatchEngine(spec).matrices(q)
    slow = BatchEngine(spec, vectorised=False).matrices(q)
    for name in ("M_full", "K_full", "C_full", "gravity_load", "tool_jacobian", "tool_position"):
        a, b = getattr(fast, name), getattr(slow, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max(), err_msg=name)


def test_field_subsets_are_columns_of_the_full_table():
    spec = load_model("paper").rigid()
    q = np.random.default_rng(5).uniform(-2, 2, (7, 6))
    engine = BatchEngine(spec)
    full = engine.evaluate(q)
    for fields in (("f",), ("peak",), ("zeta", "sag"), ("mass",)):
        part = engine.evaluate(q, fields)
        assert list(part) == column_names(spec, fields)
        for name, values in part.items():
            np.testing.assert_array_equal(values, full[name])


# --------------------------------------------------------------------------- random D-H chains


def random_inertia(rng) -> tuple[float, ...]:
    """A physical inertia tensor: principal moments obeying the triangle inequality, rotated."""
    a, b = rng.uniform(0.002, 0.05, 2)
    c = rng.uniform(abs(a - b) + 1e-4, a + b - 1e-4)
    rot, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    t = rot @ np.diag([a, b, c]) @ rot.T
    return (t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2])


def random_chain(
    rng,
    n_links: int,
    *,
    isolator: bool,
    tyre: bool = False,
    gravity: float = 9.81,
    zeta: tuple[float, float] = (0.02, 0.3),
    stiffness: tuple[float, float] = (2e4, 8e4),
) -> ModelSpec:
    """A random D-H chain on a heave platform (joint damping ratios drawn from ``zeta``)."""
    links = []
    for i in range(n_links):
        prismatic = bool(rng.random() < 0.4)
        ratio = rng.random() < 0.7  # damping ratio (the damping rule) or absolute damping
        links.append(
            Link(
                name=f"{'d' if prismatic else 'theta'}{i + 1}",
                joint="prismatic" if prismatic else "revolute",
                theta=float(rng.uniform(-math.pi, math.pi)),
                d=float(rng.uniform(-0.2, 0.3)),
                a=float(rng.uniform(-0.4, 0.4)),
                alpha=float(rng.choice([0.0, math.pi / 2, -math.pi / 2, rng.uniform(-3, 3)])),
                mass=float(rng.uniform(0.3, 5.0)),
                com=tuple(float(v) for v in rng.uniform(-0.15, 0.15, 3)),
                inertia=random_inertia(rng),
                stiffness=float(rng.uniform(*stiffness)),
                damping_ratio=float(rng.uniform(*zeta)) if ratio else None,
                damping=None if ratio else float(rng.uniform(1.0, 30.0)),
            )
        )
    platform = Platform(
        mass=float(rng.uniform(50, 300)),
        inertia=(5.0, 6.0, 7.0, 0.0, 0.0, 0.0),
        height=float(rng.uniform(0.1, 0.5)),
        mount_xyz=tuple(float(v) for v in rng.uniform(-0.3, 0.3, 3)),
        mount_rpy=tuple(float(v) for v in rng.uniform(-0.5, 0.5, 3)),
    )
    iso = None
    if isolator:
        iso = Isolator(
            unsprung_mass=30.0,
            unsprung_inertia=(1.0, 2.0, 2.5, 0.0, 0.0, 0.0),
            stiffness=1.2e5,
            damping_ratio=0.15,
            tyre_stiffness=8e5 if tyre else None,
            tyre_damping=300.0 if tyre else 0.0,
        )
    return ModelSpec(
        name="random",
        description="",
        gravity=gravity,
        platform=platform,
        isolator=iso,
        links=tuple(links),
    )


@pytest.mark.parametrize(
    ("seed", "n_links", "isolator", "tyre"),
    [(11, 3, False, False), (12, 5, True, False), (13, 4, True, True), (14, 2, False, False)],
)
def test_random_dh_chains_equal_pinocchio(seed, n_links, isolator, tyre):
    rng = np.random.default_rng(seed)
    spec = random_chain(rng, n_links, isolator=isolator, tyre=tyre)
    q = np.column_stack(
        [
            rng.uniform(-0.2, 0.2, 6) if link.joint == "prismatic" else rng.uniform(-3, 3, 6)
            for link in spec.links
        ]
    )
    for s in (spec, spec.without_gravity()):
        engine = BatchEngine(s)
        assert engine.vectorised
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            want = reference_rows(s, q, engine.frequency_hz)
        assert_rows_equal(engine.evaluate(q), want)


def test_random_chains_include_prismatic_rows():
    kinds = set()
    for seed in (11, 12, 13, 14):
        spec = random_chain(np.random.default_rng(seed), 5, isolator=False)
        kinds |= {link.joint for link in spec.links}
    assert kinds == {"revolute", "prismatic"}


# --------------------------------------------------------------------------- fallback, errors


def urdf_model(name: str, variant: str = "isolated") -> ModelSpec:
    """A built-in URDF arm (its data warnings silenced): ``isolated`` (as the file gives it),
    ``rigid``, ``no gravity`` or ``tyre`` (the isolator on a tyre: the ground is the input)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = load_model(name)
    if variant == "rigid":
        return spec.rigid()
    if variant == "no gravity":
        return spec.without_gravity()
    if variant == "tyre":
        return spec.with_isolator(tyre_stiffness=8e5, tyre_damping=300.0)
    return spec


VARIANTS = ["isolated", "rigid", "no gravity", "tyre"]


def near_default(spec: ModelSpec, rows: int, seed: int, spread: float = 0.8) -> np.ndarray:
    """Random configurations about the model's default one [rad or m]."""
    base = np.array(spec.configuration())
    return base + np.random.default_rng(seed).uniform(-spread, spread, (rows, base.size))


@pytest.mark.parametrize("name", ["panda", "ur3", "kinova"])
@pytest.mark.parametrize("variant", VARIANTS)
def test_linearize_stack_rows_are_linearize_bit_for_bit(name, variant):
    """Each row of the plan's stack holds linearize's numbers at that configuration."""
    spec = urdf_model(name, variant)
    q = near_default(spec, 4, seed=21)
    stack = linearize_stack(spec, q)
    names = spec.dof_names()
    for i, qi in enumerate(q):
        lin = linearize(spec, list(qi))
        free = [names.index(n) for n in lin.free_names]
        ff = np.ix_(free, free)
        np.testing.assert_array_equal(stack["M_full"][i], lin.M_full)
        np.testing.assert_array_equal(stack["M_full"][i][ff], lin.M)
        np.testing.assert_array_equal(stack["K_full"][i][ff], lin.K)
        np.testing.assert_array_equal(stack["C_full"][i][ff], lin.C)
        np.testing.assert_array_equal(np.diag(stack["K_spring"][i][free]), lin.K_spring)
        np.testing.assert_array_equal(stack["gravity_load"][i][free], lin.gravity_load)
        np.testing.assert_array_equal(stack["tool_jacobian"][i][:, free], lin.tool_jacobian)
        np.testing.assert_array_equal(stack["tool_position"][i], lin.tool_position)
        if lin.input_name in names:  # the input vectors from the full rows, as linearize's
            b = names.index(lin.input_name)
            np.testing.assert_array_equal(-stack["M_full"][i][free, b], lin.b_m)
            np.testing.assert_array_equal(-stack["K_full"][i][free, b], lin.b_k)
    fast = linearize_stack(spec, q, full=False)
    assert set(fast) == {"M_full", "K_full", "C_full", "K_spring"}
    for key, value in fast.items():
        np.testing.assert_array_equal(value, stack[key])


@pytest.mark.parametrize("name", ["panda", "ur3", "kinova"])
@pytest.mark.parametrize("variant", VARIANTS)
def test_urdf_arm_rows_equal_per_configuration(monkeypatch, name, variant):
    """A URDF arm goes through the stacked modal pipeline (no row one at a time here), and
    every column of every row equals the per-configuration path's."""
    from platvib.analysis import batch

    spec = urdf_model(name, variant)
    assert not is_dh_arm(spec)
    engine = BatchEngine(spec)
    assert engine.stacked and not engine.vectorised
    q = near_default(spec, 6, seed=2)
    alone = []

    def counted(engine, q, fields):
        alone.append(len(q))
        return fallback_evaluate(engine, q, fields)

    monkeypatch.setattr(batch, "fallback_evaluate", counted)
    got = engine.evaluate(q)
    assert sum(alone) == 0  # every row by the stacked pipeline
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        want = reference_rows(spec, q, engine.frequency_hz)
    assert list(got) == column_names(spec, FIELDS)
    assert_rows_equal(got, want)
    for fields in (("f",), ("sag",), ("zeta", "peak")):  # subsets: the same numbers
        for key, values in engine.evaluate(q, fields).items():
            np.testing.assert_array_equal(values, got[key], err_msg=key)


def test_urdf_arm_unstable_rows_are_nan():
    """A soft shoulder: some rows statically unstable under gravity (NaN modal columns, a
    finite sag), the others as the per-configuration path gives them."""
    spec = urdf_model("panda")
    soft = [replace(j, stiffness=30.0) if j.name == "panda_joint2" else j for j in spec.joints]
    spec = replace(spec, arm=spec.arm.with_joint_data(soft))
    q = near_default(spec, 12, seed=2, spread=1.0)
    engine = BatchEngine(spec)
    got = engine.evaluate(q)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        want = reference_rows(spec, q, engine.frequency_hz)
    unstable = np.isnan(want["f1_hz"])
    assert 0 < unstable.sum() < len(q)
    assert np.all(np.isnan(got["peak_ee_z"][unstable]))
    assert np.all(np.isfinite(got["sag_m"]))
    assert_rows_equal(got, want)


def test_urdf_arm_matrices_are_the_stack():
    spec = urdf_model("ur3")
    q = near_default(spec, 3, seed=5)
    mats = BatchEngine(spec).matrices(q)
    stack = linearize_stack(spec, q)
    for key, value in stack.items():
        np.testing.assert_array_equal(getattr(mats, key), value, err_msg=key)


def test_rocking_platform_rows_one_at_a_time():
    """A heave-pitch-roll platform (block springs, an input per wheel) keeps the
    per-configuration path, with the same columns; its matrices are not stacked."""
    from platvib.model.platform import rocking

    spec = rocking(
        load_model("paper"), [(sx * 0.4, sy * 0.3, -0.15) for sx in (1, -1) for sy in (1, -1)]
    )
    engine = BatchEngine(spec)
    assert not engine.stacked and not engine.vectorised
    q = near_default(spec, 3, seed=8)
    want = reference_rows(spec, q, engine.frequency_hz)
    assert_rows_equal(engine.evaluate(q), want)
    with pytest.raises(ArgumentError):
        engine.matrices(q)
    with pytest.raises(ConfigurationError):
        linearize_stack(spec, q)


def test_forced_pinocchio_path_equals_vectorised():
    spec = load_model("paper")
    q = np.random.default_rng(9).uniform(-3, 3, (4, 6))
    assert_rows_equal(
        BatchEngine(spec, vectorised=False).evaluate(q), BatchEngine(spec).evaluate(q)
    )


def test_unstable_configuration_gives_nan():
    # soft joints under gravity: the gravity stiffness exceeds the springs
    spec = load_model("paper").rigid()
    soft = [Link(**{**link.__dict__, "stiffness": 1.0}) for link in spec.links]
    spec = ModelSpec(**{**spec.__dict__, "links": tuple(soft)})
    q = np.array([spec.configuration()])
    with pytest.raises(UnstableError):
        modes(linearize(spec, q[0]))
    out = BatchEngine(spec).evaluate(q)
    assert np.isnan(out["f1_hz"][0]) and np.isnan(out["peak_ee_z"][0])
    assert np.isfinite(out["sag_m"][0])


def test_parse_fields():
    assert parse_fields(None) == FIELDS
    assert parse_fields("peak,f") == ("f", "peak")
    with pytest.raises(ArgumentError, match="valid: f, zeta, mass, peak, sag"):
        parse_fields("f,freq")
    with pytest.raises(ArgumentError):
        BatchEngine(load_model("paper")).evaluate(np.zeros((2, 5)))


# --------------------------------------------------------------------------- repeated eigenvalues


def twin_joints_model(mount_rpy=(0.0, 0.0, 0.0), detune: float = 0.0) -> ModelSpec:
    """Two prismatic joints (d1 horizontal, d2 vertical) tuned to one natural frequency.

    With no gravity the joints are decoupled (d1 is orthogonal to d2): ``k1 / (m1 + m2)``
    and ``k2 / m2`` are equal (for ``detune = 0``), so the rigid model has a repeated pair.
    """

    def link(name, alpha, mass, stiffness):
        return Link(
            name=name,
            joint="prismatic",
            theta=0.0,
            d=0.1,
            a=0.0,
            alpha=alpha,
            mass=mass,
            com=(0.0, 0.0, 0.0),
            inertia=(0.01, 0.01, 0.01, 0.0, 0.0, 0.0),
            stiffness=stiffness,
            damping_ratio=0.05,
        )

    m1, m2, k2 = 1.0, 2.0, 6000.0
    k1 = k2 * (m1 + m2) / m2 * (1.0 + detune)
    platform = Platform(
        mass=50.0, inertia=(1.0, 1.0, 1.0, 0.0, 0.0, 0.0), height=0.2, mount_rpy=mount_rpy
    )
    return ModelSpec(
        name="twin",
        description="",
        gravity=0.0,
        platform=platform,
        isolator=None,
        links=(link("d1", math.pi / 2, m1, k1), link("d2", 0.0, m2, k2)),
    )


def assert_rows_equal_mass_in_sum(got: dict, want: dict) -> None:
    """:func:`assert_rows_equal`, with mass_frac1 + mass_frac2 compared in sum only."""
    np.testing.assert_allclose(
        got["mass_frac1"] + got["mass_frac2"],
        want["mass_frac1"] + want["mass_frac2"],
        rtol=0,
        atol=ATOL,
    )
    got, want = dict(got), dict(want)
    for name in ("mass_frac1", "mass_frac2"):
        del got[name], want[name]
    assert_rows_equal(got, want)


@pytest.mark.parametrize("mount_rpy", [(0.0, 0.0, 0.0), (0.3, 0.0, 0.0)])
def test_repeated_frequency_rows_equal_pinocchio(mount_rpy):
    """Equal natural frequencies: the modal sum does not apply, the peak is solved directly.

    The mass fractions of a repeated pair are defined only in sum (any basis of the
    eigenspace is a set of mode shapes).
    """
    spec = twin_joints_model(mount_rpy)
    q = np.array([[0.0, 0.0], [0.05, -0.03]])
    engine = BatchEngine(spec)
    got = engine.evaluate(q)
    want = reference_rows(spec, q, engine.frequency_hz)
    np.testing.assert_allclose(got["f1_hz"], got["f2_hz"], rtol=1e-12)  # truly repeated
    assert_rows_equal_mass_in_sum(got, want)


@pytest.mark.parametrize("detune", [1e-9, 1e-6, 1e-3])
def test_nearly_repeated_frequency_rows_equal_pinocchio(detune):
    """Close but separate frequencies: every column to 1e-9.

    The individual mass fractions are ill-conditioned as the pair closes (their difference
    between the two paths is about 5e-18 / detune here), so at a 1e-9 detuning they are
    compared in sum.
    """
    spec = twin_joints_model((0.3, 0.0, 0.0), detune)
    q = np.array([[0.02, 0.01], [0.0, 0.0]])
    engine = BatchEngine(spec)
    got = engine.evaluate(q)
    want = reference_rows(spec, q, engine.frequency_hz)
    rel = got["f2_hz"] / got["f1_hz"] - 1.0
    np.testing.assert_allclose(rel, detune / 2, rtol=1e-3)  # separated by the detuning
    if detune < 1e-8:
        assert_rows_equal_mass_in_sum(got, want)
    else:
        assert_rows_equal(got, want)


@pytest.mark.parametrize("zeta", [1.0, 1.0 - 1e-10, 1.0 + 1e-8])
def test_critically_damped_slider(zeta):
    """zeta = 1 (a defective eigenvalue pair) and next to it: closed form and Pinocchio."""
    spec = slider_model()
    spec = ModelSpec(
        **{**spec.__dict__, "links": (Link(**{**spec.links[0].__dict__, "damping_ratio": zeta}),)}
    )
    grid = np.linspace(1.0, 30.0, 300)
    engine = BatchEngine(spec, grid)
    q = np.array([[0.0], [0.03]])
    got = engine.evaluate(q)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        want = reference_rows(spec, q, grid)
    assert_rows_equal(got, want)
    m, k = 2.0, 8000.0
    c = 2 * zeta * math.sqrt(k * m)
    w = 2 * math.pi * grid
    trans = np.abs((k + 1j * w * c) / (k - w**2 * m + 1j * w * c))
    # the true maximum (closed form), never below the grid's largest sample
    t_max, f_max = transmissibility_peak(k, m, zeta)
    assert t_max >= trans.max()
    np.testing.assert_allclose(got["peak_ee_z"], t_max, rtol=1e-11)
    np.testing.assert_allclose(got["peak_ee_z_hz"], f_max, rtol=1e-7)
    np.testing.assert_allclose(got["zeta1"], zeta, rtol=1e-9)


@pytest.mark.parametrize(("seed", "tyre"), [(12, False), (13, True)])
def test_direct_peak_equals_modal_sum(monkeypatch, seed, tyre):
    """Every row through the direct solve equals the modal sum on well separated rows."""
    import platvib.analysis.batch as batch

    rng = np.random.default_rng(seed)
    spec = random_chain(rng, 4, isolator=True, tyre=tyre)
    q = np.column_stack(
        [
            rng.uniform(-0.2, 0.2, 20) if link.joint == "prismatic" else rng.uniform(-3, 3, 20)
            for link in spec.links
        ]
    )
    engine = BatchEngine(spec)
    modal = engine.evaluate(q, ("peak",))
    monkeypatch.setattr(batch, "CLOSE_EIGENVALUES", math.inf)
    direct = engine.evaluate(q, ("peak",))
    ok = ~np.isnan(modal["peak_ee_z"])
    assert ok.sum() >= 10
    np.testing.assert_allclose(direct["peak_ee_z"][ok], modal["peak_ee_z"][ok], rtol=1e-10)
    # the true peak's frequency is no grid sample: two algorithms agree to rounding, not bits
    np.testing.assert_allclose(direct["peak_ee_z_hz"][ok], modal["peak_ee_z_hz"][ok], rtol=1e-10)
    assert np.array_equal(np.isnan(direct["peak_ee_z"]), ~ok)


def test_close_eigenvalue_rows_equal_brute_force():
    """The pair check (upper members of conjugate pairs) equals the check of every pair."""
    from platvib.analysis.batch import _close_eigenvalues

    rng = np.random.default_rng(21)
    n = 4
    rows = []
    for _ in range(400):
        mag = rng.uniform(10.0, 1000.0, n)
        mag[1] = mag[0] * (1.0 + rng.choice([1e-3, 5e-3, 2e-2, 0.5]))
        zeta = rng.choice([0.05, 0.3, 1.0 - 1e-6, 0.9999, 0.99995, 1.0, 1.5], n)
        lam = []
        for w, z in zip(mag, zeta):
            disc = complex(z * z - 1.0) ** 0.5
            lam += [-w * (z + disc), -w * (z - disc)]
        rows.append(np.array(lam)[rng.permutation(2 * n)])
    lam = np.array(rows)
    diff = np.abs(lam[:, :, None] - lam[:, None, :])
    scale = np.maximum(np.abs(lam)[:, :, None], np.abs(lam)[:, None, :])
    diff[:, np.arange(2 * n), np.arange(2 * n)] = np.inf
    want = np.any(diff < 1e-2 * scale, axis=(1, 2))
    assert 50 < want.sum() < 350  # both kinds of row present
    np.testing.assert_array_equal(_close_eigenvalues(lam, 1e-2), want)


@pytest.mark.parametrize("tyre", [False, True])
def test_model_updating_damps_as_the_linear_model(tyre):
    """identify's pose models take C from the engine (every damper: joints, isolator, tyre),
    and their parameter update reproduces it at the file's values; d C / d ln k of a
    ratio-given damper is the damping rule's own derivative (c / 2)."""
    from platvib.analysis.linear import linearize
    from platvib.apps.identify.sensitivity import PoseModels, select_parameters

    rng = np.random.default_rng(23_1 + tyre)
    spec = random_chain(rng, 4, isolator=True, tyre=tyre)
    params = select_parameters(spec, ("stiffness", "damping"))
    q = rng.uniform(-1.0, 1.0, (3, len(spec.joint_names)))
    pm = PoseModels(spec, params, q)
    c, dc = pm.damping(pm.p0)
    for row, qi in enumerate(q):
        ref = linearize(spec, list(qi)).C
        np.testing.assert_allclose(c[row], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    joints = {j.name: j for j in spec.joints}
    checked = 0
    for i, p in enumerate(params):
        if p.kind == "stiffness" and p.owner in joints:
            j = pm.free_names.index(p.dof)
            if joints[p.owner].damping_ratio is not None:  # c = 2 zeta sqrt(k m): c / 2
                np.testing.assert_allclose(dc[:, i, j], 0.5 * c[:, j, j], rtol=1e-14)
                checked += 1
            else:  # an absolute damper does not follow the stiffness
                assert np.all(dc[:, i, j] == 0)
    assert checked >= 1
