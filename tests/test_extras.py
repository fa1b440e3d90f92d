"""Optional dependencies are extras (issue 23 item 6): the code imports them when used, a
missing one is one error naming the extra, and ``pyproject.toml`` agrees with the code."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

import platvib
from platvib.errors import MissingExtraError, PlatvibError, import_extra

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(platvib.__file__).parent
#: The distribution that provides each optional top-level module.
DISTRIBUTIONS = {"distributed": "dask", "ruckig": "ruckig"}


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _names(requirements) -> set[str]:
    """Distribution names of requirement strings (``dask[distributed]>=1`` -> ``dask``)."""
    out = set()
    for r in requirements:
        name = r.split(";")[0]
        for sep in "[<>=!~ ":
            name = name.split(sep)[0]
        out.add(name.strip().lower())
    return out


def _extra_calls() -> list[tuple[str, str, str]]:
    """``(file, module, extra)`` of every ``import_extra("module", "extra", ...)`` call."""
    calls = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.Call)
                and getattr(node.func, "id", None) == "import_extra"
                and len(node.args) >= 2
            ):
                module, extra = (a.value for a in node.args[:2])
                calls.append((str(path.relative_to(PACKAGE)), module, extra))
    return calls


@pytest.mark.slow
def test_every_extra_the_code_names_exists_and_brings_its_module():
    extras = _project()["optional-dependencies"]
    calls = _extra_calls()
    assert {m.split(".")[0] for _, m, _ in calls} == set(DISTRIBUTIONS)
    for where, module, extra in calls:
        assert extra in extras, f"{where}: no extra {extra!r} in pyproject.toml"
        assert DISTRIBUTIONS[module.split(".")[0]] in _names(extras[extra]), (where, module)


def test_the_optional_libraries_are_not_dependencies_and_the_tests_install_them():
    project = _project()
    base = _names(project["dependencies"])
    test = _names(project["optional-dependencies"]["test"])
    optional = set(DISTRIBUTIONS.values()) | {"ruckig", "yourdfpy"}
    assert not optional & base
    assert optional <= test
    everything = set()
    for name, reqs in project["optional-dependencies"].items():
        if name not in ("test", "docs", "bench"):
            everything |= _names(reqs)
    assert everything <= test


@pytest.mark.slow
def test_no_optional_library_is_imported_at_module_level():
    """A module-level import would make ``import platvib.<module>`` need the extra."""
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
                names += [node.module or ""] if isinstance(node, ast.ImportFrom) else []
                for n in names:
                    assert n.split(".")[0] not in DISTRIBUTIONS, f"{path}: imports {n}"


@pytest.fixture
def no_distributed(monkeypatch):
    """dask.distributed made unimportable (``sys.modules[name] = None`` raises ImportError)."""
    for name in [m for m in sys.modules if m == "distributed" or m.startswith("distributed.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "distributed", None)


def test_a_missing_extra_is_a_platvib_error_and_an_import_error(no_distributed):
    with pytest.raises(MissingExtraError) as info:
        import_extra("distributed", "dask", "a sweep on a Dask scheduler")
    assert isinstance(info.value, ImportError) and isinstance(info.value, PlatvibError)
    assert str(info.value) == (
        "a sweep on a Dask scheduler needs distributed, which is not installed: "
        "pip install 'platvib[dask]'"
    )


def test_a_scheduler_sweep_without_dask_says_which_extra_in_one_line(
    no_distributed, tmp_path, capsys
):
    from platvib.cli.main import main

    status = main(
        [
            "sweep",
            "--rigid",
            "--grid",
            "theta2=-1:1:2",
            "--scheduler",
            "tcp://127.0.0.1:1",
            "--out",
            str(tmp_path / "s"),
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert len(err) == 1 and "pip install 'platvib[dask]'" in err[0], err


def test_a_move_without_ruckig_warns_that_the_comparison_needs_the_extra(monkeypatch):
    """The jerk-limited comparison is left out, with a warning naming the extra; the move
    itself is planned."""
    from platvib.analysis.linear import linearize
    from platvib.apps.move.plan import plan_move
    from platvib.model.spec import load_model

    for name in [m for m in sys.modules if m == "ruckig" or m.startswith("ruckig.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "ruckig", None)
    lin = linearize(load_model("paper"), None)
    result = plan_move(lin, "x", distance=1.0, vmax=0.8, amax=2.0, shaper="zvd")
    assert result.jerk_limited is None
    assert any("platvib[move]" in w for w in result.warnings), result.warnings
