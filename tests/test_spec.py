"""Model-file validation: every bad input is a SpecError naming the file and the field."""

from __future__ import annotations

import copy
import math
import sys

import pytest

from platvib.errors import ModelNotFoundError, PlatvibError, SpecError
from platvib.model.spec import BUILTIN_DIR, MAX_LINKS, load_model, parse_model

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def dump_toml(doc: dict) -> str:
    """A minimal TOML writer for model documents (top-level scalars, tables, [[links]])."""
    lines = []
    for key, value in doc.items():
        if not isinstance(value, (dict, list)) or (
            isinstance(value, list) and not (value and isinstance(value[0], dict))
        ):
            lines.append(f"{key} = {_toml_value(value)}")
    for key, value in doc.items():
        if isinstance(value, dict):
            lines.append(f"\n[{key}]")
            for k, v in value.items():
                lines.append(f"{k} = {_toml_value(v)}")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for item in value:
                lines.append(f"\n[[{key}]]")
                for k, v in item.items():
                    lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def paper_doc() -> dict:
    return tomllib.loads((BUILTIN_DIR / "paper.toml").read_text())


def mutate(doc: dict, path: str, value=..., delete: bool = False) -> dict:
    """Copy of doc with the value at a dotted path (``links.2.mass``) replaced or deleted."""
    doc = copy.deepcopy(doc)
    *parents, last = path.split(".")
    node = doc
    for p in parents:
        node = node[int(p)] if isinstance(node, list) else node[p]
    key = int(last) if isinstance(node, list) else last
    if delete:
        del node[key]
    else:
        node[key] = value
    return doc


def test_builtin_paper_model_loads():
    spec = load_model("paper")
    assert spec.name == "paper"
    assert spec.joint_names == ("theta1", "theta2", "theta3", "theta4", "theta5", "theta6")
    assert spec.dof_names()[:2] == ("z_u", "z_s")
    assert spec.input_dof() == "z_u" and spec.rigid().input_dof() == "z_s"
    assert [link.stiffness for link in spec.links] == [1e4] * 5 + [7500.0]
    assert all(link.damping_ratio == 0.1 for link in spec.links)
    # Table I D-H values as printed
    assert [link.d for link in spec.links] == [0.08916, 0, 0, 0.10915, 0.09465, 0.0823]
    assert [link.a for link in spec.links] == [0, -0.425, -0.39225, 0, 0, 0]
    assert spec.platform.height == 0.2
    assert len(spec.configuration()) == 6


def test_roundtrip_of_the_writer(paper_doc, tmp_path):
    path = tmp_path / "copy.toml"
    path.write_text(dump_toml(paper_doc))
    assert load_model(path) == load_model("paper")


BAD_CASES = [
    # (path, value, delete, expected field, expected words)
    ("grvity", 9.81, False, "grvity", "unknown key"),
    ("links.2.stifness", 1.0, False, "links[2].stifness", "unknown key"),
    ("platform.mass", None, True, "platform.mass", "missing"),
    ("links.0.mass", 0.0, False, "links[0].mass", "> 0"),
    ("links.1.mass", -3.0, False, "links[1].mass", "> 0"),
    ("links.1.mass", float("nan"), False, "links[1].mass", "finite"),
    ("links.4.stiffness", -1.0, False, "links[4].stiffness", "> 0"),
    ("links.4.stiffness", float("inf"), False, "links[4].stiffness", "finite"),
    ("links.3.damping_ratio", -0.1, False, "links[3].damping_ratio", ">= 0"),
    ("links.3.damping", 5.0, False, "links[3].damping", "not both"),
    ("links.2.inertia", [1.0, 1.0, -1.0], False, "links[2].inertia", "positive definite"),
    ("links.2.inertia", [1.0, 1.0, 3.0], False, "links[2].inertia", "triangle"),
    (
        "links.2.inertia",
        [1.0, 1.0, 1.0, 2.0, 0.0, 0.0],
        False,
        "links[2].inertia",
        "positive definite",
    ),
    ("links.2.inertia", [1.0, 1.0], False, "links[2].inertia", "3 or 6 elements"),
    ("links.0.com", [0.0, 0.0], False, "links[0].com", "3 elements"),
    ("links.0.com", [0.0, "x", 0.0], False, "links[0].com[1]", "number"),
    ("links.0.mass", "3.7", False, "links[0].mass", "number"),
    ("links.0.joint", "spherical", False, "links[0].joint", "revolute, prismatic"),
    ("links.1.name", "theta1", False, "links[1].name", "used twice"),
    ("links.1.name", "z_s", False, "links[1].name", "reserved"),
    ("links.1.name", "bad name", False, "links[1].name", "identifier"),
    ("links.1.range", [1.0, -1.0], False, "links[1].range", "low < high"),
    ("platform.inertia", [1.0, 2.0, 4.0], False, "platform.inertia", "triangle"),
    ("platform.mount", {"xyz": [0.0, 0.0]}, False, "platform.mount.xyz", "3 elements"),
    (
        "platform.mount",
        {"xyz": [0.0, 0.0, 0.0], "rot": [0, 0, 0]},
        False,
        "platform.mount.rot",
        "unknown key",
    ),
    ("isolator.damping_ratio", None, True, "isolator.damping_ratio", "missing"),
    ("isolator.tyre_damping", 10.0, False, "isolator.tyre_damping", "without tyre_stiffness"),
    ("isolator.stiffness", 0.0, False, "isolator.stiffness", "> 0"),
    ("isolator.unsprung_mass", -40.0, False, "isolator.unsprung_mass", "> 0"),
    ("configurations.default", [0.0, 1.0], False, "configurations.default", "6 elements"),
    ("gravity", -9.81, False, "gravity", ">= 0"),
    ("links", [], False, "links", "at least one"),
    ("platform", 3.0, False, "platform", "table"),
]


@pytest.mark.parametrize(
    "path,value,delete,field,words", BAD_CASES, ids=[f"{c[0]}={c[1]!r}"[:40] for c in BAD_CASES]
)
def test_bad_model_files_name_file_and_field(
    paper_doc, tmp_path, path, value, delete, field, words
):
    doc = mutate(paper_doc, path, value, delete)
    file = tmp_path / "bad.toml"
    file.write_text(dump_toml(doc))
    with pytest.raises(SpecError) as info:
        load_model(file)
    err = info.value
    assert err.file == str(file)
    assert err.field == field
    assert words in err.message
    text = str(err)
    assert str(file) in text and field in text and "\n" not in text


@pytest.mark.slow
def test_chain_length_is_capped_before_pinocchio(paper_doc, tmp_path):
    link = paper_doc["links"][1]
    for n in (MAX_LINKS + 1, 5000):
        doc = dict(paper_doc, links=[dict(link, name=f"j{i}") for i in range(n)])
        doc.pop("configurations")
        file = tmp_path / f"long{n}.toml"
        file.write_text(dump_toml(doc))
        with pytest.raises(SpecError, match="cap"):
            load_model(file)
    doc = dict(paper_doc, links=[dict(link, name=f"j{i}") for i in range(MAX_LINKS)])
    doc.pop("configurations")
    assert len(parse_model(doc).links) == MAX_LINKS


def test_invalid_toml_and_missing_files(tmp_path):
    file = tmp_path / "broken.toml"
    file.write_text("name = 'x'\n[platform\nmass = 1\n")
    with pytest.raises(SpecError, match="invalid TOML"):
        load_model(file)
    with pytest.raises(ModelNotFoundError) as info:
        load_model(tmp_path / "nope.toml")
    assert isinstance(info.value, FileNotFoundError) and "built-in" in str(info.value)
    with pytest.raises(ModelNotFoundError):
        load_model("no_such_builtin")


def test_errors_derive_from_builtins():
    assert issubclass(SpecError, PlatvibError) and issubclass(SpecError, ValueError)


def test_dataclasses_validate_when_built_in_python():
    spec = load_model("paper")
    import dataclasses

    with pytest.raises(SpecError, match="mass"):
        dataclasses.replace(spec.links[0], mass=-1.0)
    with pytest.raises(SpecError, match="triangle"):
        dataclasses.replace(spec.platform, inertia=(1.0, 1.0, 5.0, 0, 0, 0))
    with pytest.raises(SpecError, match="not both"):
        dataclasses.replace(spec.isolator, damping=100.0)
    # the variant helpers keep a valid spec
    iso = spec.with_isolator(damping=1000.0)
    assert iso.isolator.damping == 1000.0 and iso.isolator.damping_ratio is None


def test_configurations_and_q(tmp_path):
    from platvib.errors import ConfigurationError

    spec = load_model("paper")
    assert spec.configuration("home") == (0.0,) * 6
    with pytest.raises(ConfigurationError, match="unknown configuration"):
        spec.configuration("nope")
    with pytest.raises(ConfigurationError, match="needs 6 values"):
        spec.configuration(q=[0.0, 1.0])
    with pytest.raises(ConfigurationError, match="finite"):
        spec.configuration(q=[0.0, 1.0, 2.0, 3.0, 4.0, float("nan")])


@pytest.mark.parametrize(
    "text", ["x = " + "[" * 900 + "]" * 900, "x = " + "{a = " * 900 + "1" + "}" * 900]
)
def test_toml_nested_900_deep_is_one_error(tmp_path, text):
    file = tmp_path / "deep.toml"
    file.write_text("name = 'x'\n" + text + "\n")
    with pytest.raises(SpecError, match="nested too deeply"):
        load_model(file)


@pytest.mark.parametrize("name", ["a/b", "..\\\\x", "cost $x", "tab\there", "", " ", "n" * 200])
def test_model_names_that_reach_files_and_plots_are_refused(paper_doc, tmp_path, name):
    file = tmp_path / "m.toml"
    file.write_text(dump_toml({**paper_doc, "name": name}))
    with pytest.raises(SpecError, match="model name") as info:
        load_model(file)
    assert info.value.field == "name" and "\n" not in str(info.value)
