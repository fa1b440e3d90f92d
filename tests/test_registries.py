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
