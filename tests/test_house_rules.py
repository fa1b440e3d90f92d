"""One home per rule: the first-order form, the damping rule, reserved names, stability.

Also the two defects that rules written twice caused (issue 11): a D-H link named
``tool_joint`` passed validation and then crashed Pinocchio; a ``dataclasses.replace`` copy of
a linear model shared its cache and skipped the stability check.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _sources import parsed, source

import platvib
from platvib import errors
from platvib.analysis.frf import frequency_grid, frf
from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes
from platvib.analysis.statespace import NEAR_REAL_RTOL, first_order, near_real
from platvib.cli import main
from platvib.cli.flags import error_line, field_flags, to_flags
from platvib.errors import ArgumentError, SpecError, UnstableError
from platvib.model.arm import ArmDataWarning
from platvib.model.damping import damping_coefficient, damping_ratio, joint_damping
from platvib.model.names import RESERVED_NAMES, URDF_ELEMENTS, reserved_reason
from platvib.model.spec import BUILTIN_DIR, load_model, parse_model
from platvib.model.urdf import generate_urdf

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@pytest.fixture(scope="module")
def paper():
    return load_model("paper")


# ------------------------------------------------------------------ first-order form


def test_first_order_is_the_textbook_matrix(rng):
    n = 4
    a = rng.normal(size=(n, n))
    m = a @ a.T + n * np.eye(n)
    k = rng.normal(size=(n, n))
    k = k @ k.T + np.eye(n)
    c = 0.1 * k
    got = first_order(m, c, k)
    minv = np.linalg.inv(m)
    want = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ c]])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # identity mass and a batch of systems
    np.testing.assert_array_equal(first_order(None, c, k)[n:, :n], -k)
    batch = first_order(np.stack([m, 2 * m]), np.stack([c, c]), np.stack([k, k]))
    np.testing.assert_allclose(batch[1, n:, :n], -0.5 * minv @ k, rtol=1e-12)


def test_first_order_eigenvalues_are_those_of_a_damped_oscillator():
    m, c, k = 2.0, 3.0, 800.0
    lam = np.linalg.eigvals(first_order(np.array([[m]]), np.array([[c]]), np.array([[k]])))
    wn, zeta = math.sqrt(k / m), c / (2 * math.sqrt(k * m))
    want = -zeta * wn + 1j * wn * math.sqrt(1 - zeta**2)
    assert min(abs(lam - want)) < 1e-12 * wn


def test_near_real_tolerance():
    lam = np.array([-1.0 + 0.5e-9j, -1.0 + 2e-9j, 3.0 - 1e-10j, 1j])
    assert near_real(lam).tolist() == [True, False, True, False]
    assert NEAR_REAL_RTOL == 1e-9


# ------------------------------------------------------------------ damping rule


def test_damping_rule_both_ways():
    assert damping_coefficient(0.1, 1e4, 2.0) == pytest.approx(2 * 0.1 * math.sqrt(2e4), rel=1e-15)
    assert damping_ratio(damping_coefficient(0.3, 5.0, 7.0), 5.0, 7.0) == pytest.approx(0.3)
    arr = damping_coefficient(np.array([0.1, 0.2]), np.array([1.0, 4.0]), 1.0)
    np.testing.assert_allclose(arr, [0.2, 0.8])
    assert joint_damping(10.0, 3.0, None, 1.0) == 3.0
    assert joint_damping(100.0, None, 0.5, 1.0) == pytest.approx(10.0)


def test_linear_model_uses_the_damping_rule(paper):
    lin = linearize(paper)
    for i, name in enumerate(lin.free_names):
        if name not in paper.joint_names:
            continue
        link = next(j for j in paper.joints if j.name == name)
        want = damping_coefficient(link.damping_ratio, link.stiffness, lin.M[i, i])
        assert lin.C[i, i] == pytest.approx(want, rel=1e-12)


# ------------------------------------------------------------------ reserved names


def test_every_generated_urdf_name_is_reserved(paper):
    urdf = generate_urdf(paper)
    import re

    generated = set(re.findall(r'(?:link|joint) name="([^"]+)"', urdf))
    user = set(paper.joint_names)
    for name in generated - user:
        assert reserved_reason(name), name
    assert set(URDF_ELEMENTS) <= RESERVED_NAMES


@pytest.mark.parametrize("name", ["tool_joint", "tool", "world", "platform", "link3", "arm_mount"])
def test_a_link_named_after_a_generated_element_is_refused(name):
    data = tomllib.loads((BUILTIN_DIR / "paper.toml").read_text())
    data["links"][1]["name"] = name
    with pytest.raises(SpecError) as info:
        parse_model(data, source="m.toml")
    assert info.value.field == "links[1].name"
    assert "reserved" in str(info.value)


def test_tool_joint_link_is_one_line_from_the_cli(tmp_path, capsys):
    text = (
        (BUILTIN_DIR / "paper.toml").read_text().replace('name = "theta3"', 'name = "tool_joint"')
    )
    assert "tool_joint" in text
    path = tmp_path / "m.toml"
    path.write_text(text)
    status = main(["modes", str(path), "--json"])
    out, err = capsys.readouterr()
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "tool_joint" in err and "reserved" in err


# ------------------------------------------------------------------ the cache of a copy


def test_a_copy_does_not_inherit_the_stability_check(paper):
    lin = linearize(paper)
    frf(lin, ["ee_z"], np.array([1.0, 2.0]))  # caches "stable" on lin
    bad = dataclasses.replace(lin, K=-lin.K)
    assert bad._cache == {} and bad._cache is not lin._cache
    with pytest.raises(UnstableError, match="statically unstable"):
        frf(bad, ["ee_z"], np.array([1.0, 2.0]))
    with pytest.raises(UnstableError, match="statically unstable"):
        modes(bad)


def test_one_unstable_message_names_the_cause(paper):
    lin = linearize(paper, gravity=False)
    bad = dataclasses.replace(lin, K=-lin.K)
    with pytest.raises(UnstableError, match="springs are not positive definite"):
        frf(bad, ["ee_z"], np.array([1.0]))
    with pytest.raises(UnstableError, match="springs are not positive definite"):
        modes(bad)


def test_repr_summarises(paper):
    text = repr(linearize(paper))
    assert "variant='isolated'" in text and "natural_hz=[3.764" in text
    assert "array" not in text and len(text) < 400


# ------------------------------------------------------------------ parameters, not flags

_LIBRARY = ("model", "analysis", "apps")
_FLAG = re.compile(r"--[A-Za-z]")


def _flag_literals(path) -> list[str]:
    """``LINE: text`` of each string literal (f-string parts included, docstrings not) of
    ``path`` that names a command-line flag."""
    tree = parsed(path)
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            first = node.body[0] if node.body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docstrings.add(id(first.value))
    return [
        f"{path}:{node.lineno}: {node.value!r}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and id(node) not in docstrings
        and _FLAG.search(node.value)
    ]


def test_the_library_speaks_in_parameters_not_flags():
    """No message of model/analysis/apps names a CLI flag (issue 23): a Python caller gets
    the parameter's name; ``platvib.cli.flags`` maps it to the flag once, for the CLI."""
    root = Path(platvib.__file__).parent
    found = [
        hit
        for layer in _LIBRARY
        for p in sorted((root / layer).rglob("*.py"))
        for hit in _flag_literals(p)
    ]
    assert not found, "flags named outside cli/:\n" + "\n".join(found)


def test_the_flag_check_can_fail(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(
        '"""Docstrings may say ``platvib frf --json``."""\n'
        'def f(x):\n    raise ValueError(f"{x}: use --fmin")\n'
    )
    hits = _flag_literals(bad)
    assert len(hits) == 1 and ":3:" in hits[0] and "--fmin" in hits[0]


def test_frequency_grid_names_its_parameters():
    with pytest.raises(ArgumentError) as info:
        frequency_grid(0, 1)
    assert info.value.field == "fmin_hz/fmax_hz" and "--" not in str(info.value)


def test_the_cli_maps_parameters_to_flags_once():
    assert to_flags("need 0 < fmin_hz < fmax_hz, got fmin_hz=0, fmax_hz=1") == (
        "need 0 < --fmin < --fmax, got --fmin=0, --fmax=1"
    )
    assert to_flags("pass resume=True to continue") == "pass --resume to continue"
    assert to_flags("use method='frequency' or another hold") == (
        "use --method frequency or another hold"
    )
    # one-word names are English words too: only their assignments are flags
    assert to_flags("speed 0 m/s; the track_coherence") == "speed 0 m/s; the --track-coherence"
    assert (
        to_flags("theta2=-3.14:3.14:64, links[3].k_min") == "theta2=-3.14:3.14:64, links[3].k_min"
    )
    assert field_flags("k_min/k_max") == "--k-min/--k-max"
    assert field_flags("links[3].inertia") == "links[3].inertia"
    err = ArgumentError("must be > 0, got 0", file="m.toml", field="max_sag")
    assert error_line(err) == "m.toml: --max-sag: must be > 0, got 0"


def test_frequency_grid_error_in_the_cli_names_the_flags(capsys):
    assert main(["frf", "paper", "--fmin", "0", "--fmax", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("platvib frf: error: --fmin/--fmax: need 0 < --fmin < --fmax")
    assert len(err.splitlines()) == 1


# ------------------------------------------------------------------ errors and warnings


def test_errors_module_exports_every_exception_and_warning():
    public = {
        name
        for name, obj in vars(errors).items()
        if isinstance(obj, type)
        and issubclass(obj, (Exception, Warning))
        and obj.__module__ == errors.__name__
    }
    assert public == set(errors.__all__)
    assert "IllConditionedError" in errors.__all__
    for name in errors.__all__:
        cls = getattr(errors, name)
        assert issubclass(cls, (errors.PlatvibError, errors.PlatvibWarning)), name


def test_every_warning_platvib_issues_derives_from_platvib_warning():
    """Each ``warnings.warn``/``warn_explicit`` call outside cli/ names a category, and each
    warning class platvib defines derives from PlatvibWarning."""
    root = Path(platvib.__file__).parent
    bad = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(parsed(path)):
            if isinstance(node, ast.ClassDef) and node.name.endswith("Warning"):
                module = importlib.import_module(
                    ".".join(path.relative_to(root.parent).with_suffix("").parts)
                )
                if not issubclass(getattr(module, node.name), errors.PlatvibWarning):
                    bad.append(f"{path}:{node.lineno}: class {node.name}")
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("warn", "warn_explicit")
                and isinstance(node.func.value, ast.Name)
                and node.func.value.id == "warnings"
            ):
                given = len(node.args) >= 2 or any(k.arg == "category" for k in node.keywords)
                if not given:
                    bad.append(f"{path}:{node.lineno}: warnings.{node.func.attr} without category")
    assert not bad, "\n".join(bad)
    assert issubclass(ArmDataWarning, errors.PlatvibWarning)


def test_one_name_per_modal_quantity(paper):
    m = modes(linearize(paper))
    with pytest.warns(errors.PlatvibDeprecationWarning, match="damped_frequencies_hz"):
        old = m.damped_hz
    np.testing.assert_array_equal(old, m.damped_frequencies_hz)
    with pytest.warns(errors.PlatvibDeprecationWarning, match="damping_ratios"):
        old = m.zeta
    np.testing.assert_array_equal(old, m.damping_ratios)


# ------------------------------------------------------------------ the front door


def test_import_platvib_stays_cheap():
    """``import platvib`` loads no third-party library (the front door is lazy)."""
    code = (
        "import sys, platvib\n"
        "heavy = ('numpy', 'scipy', 'pinocchio', 'control', 'matplotlib', 'pandas')\n"
        "print(','.join(m for m in heavy if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


@pytest.mark.parametrize(
    "door",
    [
        "platvib",
        "platvib.control",
        "platvib.estimation",
        "platvib.identify",
        "platvib.modal",
        "platvib.move",
    ],
)
def test_every_front_door_name_resolves(door):
    module = importlib.import_module(door)
    for name in module.__all__:
        assert getattr(module, name) is not None, f"{door}.{name}"
    assert set(errors.__all__) <= set(platvib.__all__)
    assert platvib.control is importlib.import_module("platvib.control")


def user_facing_imports(repo: Path) -> list[str]:
    """``FILE: import`` of every ``platvib.X`` import in the notebooks, the README and the
    manual whose ``X`` is not a front door."""
    doors = {f"platvib.{d}" for d in platvib._FRONT_DOORS}
    files = [repo / "README.md", *sorted((repo / "notebooks").glob("*.ipynb"))]
    files += sorted(p for p in (repo / "docs").rglob("*.md") if "_build" not in p.parts)
    pattern = re.compile(r"(?:from|import)\s+(platvib\.[\w.]+)")
    return [
        f"{f.relative_to(repo)}: {m}"
        for f in files
        for m in pattern.findall(f.read_text())
        if m not in doors
    ]


def test_users_import_from_the_front_doors(tmp_path):
    """Notebooks, README and guides import ``platvib`` and its topic doors, no deeper."""
    repo = Path(platvib.__file__).resolve().parents[1]
    assert user_facing_imports(repo) == []
    (tmp_path / "notebooks").mkdir()
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text("from platvib.move import plan_move\n")
    (tmp_path / "docs" / "x.md").write_text("from platvib.apps.move.plan import system_for\n")
    assert user_facing_imports(tmp_path) == ["docs/x.md: platvib.apps.move.plan"]


def test_two_pi_has_one_definition():
    root = Path(platvib.__file__).parent
    found = [
        f"{p.relative_to(root)}"
        for p in sorted(root.rglob("*.py"))
        if re.search(r"^TWO_PI\s*=", source(p), re.M)
    ]
    assert found == ["constants.py"]
