"""Extension points (issue 23 item 4): controllers and floor spectra are each registered in one
table, and a new one is usable everywhere the built-ins are, without touching another file."""

from __future__ import annotations

import numpy as np
import pytest

from platvib.analysis import spectra
from platvib.analysis.excitation import ISO8608PSD, WhitePSD, ground_psd, iso8608, white
from platvib.analysis.linear import linearize
from platvib.apps.control import CONTROLLERS, ActivePlant, ControlSettings, design_controller
from platvib.apps.control import registry as controllers
from platvib.apps.control.loop import passive_controller
from platvib.cli.main import build_parser, main
from platvib.errors import ArgumentError
from platvib.model.spec import load_model

# ------------------------------------------------------------------ controllers


def test_the_built_in_controllers_are_the_table():
    assert controllers.controller_names() == ("passive", "skyhook", "semi-active", "lqr")
    assert CONTROLLERS == controllers.controller_names()
    assert controllers.controller_names(model_based=True) == ("lqr",)
    assert not controllers.controller_kind("semi-active").linear
    with pytest.raises(ArgumentError, match="unknown controller 'nope' .*passive, skyhook"):
        ControlSettings(controller="nope")


@pytest.fixture
def a_new_controller():
    """A controller registered by a test alone (the passive loop under another name)."""
    made = []

    @controllers.register_controller("test-passive", summary="a test's controller")
    def design(core, shaped, settings):
        made.append(settings.controller)
        return passive_controller(core.m)

    yield made
    del controllers._TABLE["test-passive"]


def test_a_registered_controller_is_designed_and_offered_by_the_cli(a_new_controller):
    spec = load_model("paper")
    core = ActivePlant.from_linear(linearize(spec), None)
    settings = ControlSettings(controller="test-passive")
    ctrl = design_controller(core, core.shaped(settings.psd, settings.band_hz), settings)
    assert a_new_controller == ["test-passive"] and ctrl.name == "passive" and ctrl.D.size == 0
    # not model-based: no schedule, no discrete design
    with pytest.raises(ArgumentError, match="scheduling applies to controller='lqr'"):
        ControlSettings(controller="test-passive", schedule="grid")
    parser = build_parser()
    args = parser.parse_args(["control", "--controller", "test-passive"])
    assert args.controller == "test-passive"


def test_a_name_is_registered_once():
    with pytest.raises(ValueError, match="registered already"):
        controllers.register_controller("lqr")(lambda core, shaped, settings: None)


def test_the_cli_refuses_an_unregistered_controller(capsys):
    with pytest.raises(SystemExit) as info:
        main(["control", "--controller", "nope"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "'nope'" in err and "'semi-active'" in err


# ------------------------------------------------------------------ floor spectra


def test_the_built_in_spectra_are_the_table(tmp_path):
    assert spectra.spectrum_names()[:3] == ("iso8608", "white", "csv")
    iso = spectra.parse_floor("iso8608:D", 2.0)
    assert isinstance(iso, ISO8608PSD) and iso.road_class == "D" and iso.speed == 2.0
    f = np.array([1.0, 10.0])
    np.testing.assert_array_equal(iso(f), iso8608("D", 2.0)(f))
    lvl = spectra.floor_psd("white", "2e-6")
    assert isinstance(lvl, WhitePSD) and float(lvl(3.0)) == float(white(2e-6)(3.0))
    table = tmp_path / "floor.csv"
    table.write_text("frequency_hz,psd\n1,1e-6\n100,1e-8\n")
    tab = spectra.parse_floor(f"csv:{table}")
    assert float(tab(1.0)) == pytest.approx(1e-6, rel=1e-12)
    # ground_psd (the isolate command's) reads the same table
    assert ground_psd(None, 1.0, white_level=2e-6) == lvl


@pytest.mark.parametrize(
    ("text", "match"),
    [("iso8608", "not KIND:VALUE"), ("pink:3", "unknown floor spectrum 'pink'"),
     ("white:loud", "a white level is a number"), ("iso8608:Z", "unknown ISO 8608 class")],
)  # fmt: skip
def test_bad_floor_texts(text, match):
    with pytest.raises(ArgumentError, match=match):
        spectra.parse_floor(text, 1.0)


def test_a_registered_spectrum_is_built_by_name():
    @spectra.register_spectrum("test-flat", metavar="LEVEL")
    def build(value, speed):
        return white(2.0 * float(value))

    try:
        psd = spectra.parse_floor("test-flat:1e-6")
        assert "test-flat" in spectra.spectrum_names() and float(psd(5.0)) == 2e-6
    finally:
        del spectra._TABLE["test-flat"]


def test_isolate_reads_the_floor_table(capsys):
    assert main(["isolate", "paper", "--floor", "pink:3"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "platvib isolate: error: --floor: unknown floor spectrum 'pink' (valid: "
        + ", ".join(spectra.spectrum_names())
        + ")\n"
    )


# ------------------------------------------------------------------ sweep columns


@pytest.fixture
def a_new_column():
    """A sweep column registered by a test alone: the tool's height, from the engine's
    matrices (checked against one linearisation per configuration, another code path)."""
    from platvib.apps import sweep_columns

    @sweep_columns.register_column("test_tool_z_m", unit="m", help="a test's tool height [m]")
    def tool_z(engine, q):
        return engine.matrices(q).tool_position[:, 2]

    yield "test_tool_z_m"
    del sweep_columns._COLUMNS["test_tool_z_m"]


def test_a_registered_sweep_column_is_in_the_table_the_plan_the_cli_and_the_map(
    a_new_column, tmp_path, capsys
):
    from platvib.apps.sweep import sweep
    from platvib.apps.sweep_plan import make_plan
    from platvib.plot.maps import column_unit

    name = a_new_column
    spec = load_model("paper").rigid()
    table = sweep(spec, grid="theta2=-1:1:3,theta3=0:1:2", fields=f"f,{name}")
    assert list(table.columns)[-1] == name and "f1_hz" in table.columns
    for _, row in table.iterrows():
        q = [row[j] for j in spec.joint_names]
        assert row[name] == pytest.approx(linearize(spec, q).tool_position[2], abs=1e-12)
    # the plan lists it, a table of it alone has it, the default fields leave it out
    plan = make_plan(spec, grid="theta2=-1:1:3", fields=name)
    assert plan.columns() == ["point", *spec.joint_names, name]
    assert name not in make_plan(spec, grid="theta2=-1:1:3").columns()
    assert name in sweep(spec, grid="theta2=-1:1:3", fields=name).columns
    # the map prints its unit; the command line offers and computes it
    assert column_unit(name) == "m"
    assert name in build_parser()._subparsers._group_actions[0].choices["sweep"].format_help()
    out = tmp_path / "s"
    assert main(
        [
            "sweep",
            "paper",
            "--rigid",
            "--grid",
            "theta2=-1:1:3",
            "--fields",
            name,
            "--out",
            str(out),
        ]
    ) in (0, None)
    from platvib.apps.sweep_store import read_sweep

    assert name in read_sweep(out).columns


def test_sweep_columns_refuse_taken_names_and_list_the_registered_ones(a_new_column):
    from platvib.apps import sweep_columns

    for taken in ("f", "sag_m", "ee_z", a_new_column):
        with pytest.raises(ArgumentError, match="is taken"):
            sweep_columns.register_column(taken, unit="-", help="")(lambda engine, q: q[:, 0])
    with pytest.raises(ArgumentError, match=f"unknown field 'nope' .*sag, {a_new_column}"):
        sweep_columns.parse_sweep_fields("f,nope")
    assert sweep_columns.parse_sweep_fields(f"{a_new_column},sag,f") == ("f", "sag", a_new_column)


# ------------------------------------------------------------------ the damping rule's mass

#: The rule's functions whose argument is the mass a damping ratio refers to.
_RULE_CALLS = {
    "damping_coefficient",
    "damping_ratio",
    "joint_damping",
    "damping_stiffness_derivative",
    "mount_matrices",
}
#: Files of another work item that still index ``M[i, i]`` for the rule themselves (to be
#: routed through ``reference_mass`` there; an entry here is a known, listed exception).
_PENDING: set[str] = set()


def _diagonal_pick(node) -> bool:
    """``X[i, i]`` or ``X[..., i, i]``: the caller choosing a mass matrix's diagonal entry."""
    import ast

    if not isinstance(node, ast.Subscript) or not isinstance(node.slice, ast.Tuple):
        return False
    idx = node.slice.elts
    return len(idx) >= 2 and ast.dump(idx[-1]) == ast.dump(idx[-2])


@pytest.mark.slow
def test_callers_of_the_damping_rule_leave_the_choice_of_mass_to_it():
    """Changing which mass a ratio refers to touches ``model/damping.py`` only
    (``reference_mass``): no caller of the rule picks ``M[i, i]`` itself."""
    import ast
    from pathlib import Path

    import platvib

    root = Path(platvib.__file__).parent
    found = []
    for path in sorted(root.rglob("*.py")):
        rel = str(path.relative_to(root))
        if rel in _PENDING or rel == "model/damping.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Call):
                continue
            name = getattr(node.func, "id", getattr(node.func, "attr", None))
            if name in _RULE_CALLS and any(
                _diagonal_pick(sub) for arg in node.args for sub in ast.walk(arg)
            ):
                found.append(f"{rel}:{node.lineno} {name}")
    assert not found, "callers picking the rule's mass themselves:\n" + "\n".join(found)


def test_the_planted_mass_pick_is_found():
    import ast

    call = ast.parse("damping_coefficient(1.0, k, lin.M_full[i_s, i_s])").body[0].value
    assert any(_diagonal_pick(sub) for sub in ast.walk(call.args[2]))
    ok = ast.parse("damping_coefficient(1.0, k, reference_mass(lin.M_full, i_s))").body[0].value
    assert not any(_diagonal_pick(sub) for sub in ast.walk(ok.args[2]))


def test_the_rule_chooses_the_diagonal_and_the_mounts_share():
    from platvib.model.damping import mount_reference_mass, reference_mass

    m = np.array([[2.0, 0.3], [0.3, 5.0]])
    assert reference_mass(m, 1) == 5.0
    np.testing.assert_array_equal(reference_mass(np.stack([m, 2 * m]), 0), [2.0, 4.0])
    assert mount_reference_mass(80.0, 1e4, 4e4) == pytest.approx(20.0)
