"""The manual's generators (docs/_ext/): the command-line reference covers the parser it is made
from, the API reference every public module, and docstring bars stay text."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import pytest

from platvib.cli.main import build_parser

EXT = Path(__file__).resolve().parent.parent / "docs" / "_ext"


def _load(name):
    spec = importlib.util.spec_from_file_location(f"_docs_{name}", EXT / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def cliref():
    return _load("cliref")


def _subcommands(parser):
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return action.choices


def _flags(parser):
    return [
        flag
        for action in parser._actions
        if action.help != argparse.SUPPRESS
        for flag in action.option_strings
    ]


def _missing(text, parser):
    missing = []
    for name, sub in _subcommands(parser).items():
        if f".. _cli-{name}:" not in text or f"\nplatvib {name}\n" not in text:
            missing.append(name)
        # every flag of the subcommand is documented in its own section
        start = text.index(f".. _cli-{name}:") if f".. _cli-{name}:" in text else 0
        end = text.find(".. _cli-", start + 1)
        section = text[start : end if end > 0 else len(text)]
        missing += [f"{name} {flag}" for flag in _flags(sub) if f"``{flag}" not in section]
        for action in sub._actions:
            if action.choices and not isinstance(action.choices, dict):
                missing += [
                    f"{name} {action.dest}={c}" for c in action.choices if f"``{c}``" not in section
                ]
    return missing


def test_every_subcommand_and_flag_is_in_the_reference(cliref):
    parser = build_parser()
    text = cliref.render(parser)
    assert len(_subcommands(parser)) >= 12
    assert _missing(text, parser) == []


def test_the_reference_follows_the_parser_not_a_list(cliref):
    # a command added to the parser appears in the reference, with its flags and choices
    parser = build_parser()
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    new = action.add_parser("newcmd", description="platvib newcmd: a command added in a test.")
    new.add_argument("--alpha-beta", metavar="V", help="a flag with |bars| and *stars*")
    new.add_argument("--kind", choices=["one", "two"], default="one", help="default %(default)s")
    text = cliref.render(parser)
    assert _missing(text, parser) == []
    assert "a command added in a test." in text
    assert r"a flag with \|bars\| and \*stars\*" in text  # plain help text is escaped
    assert "default one" in text  # %(default)s expanded as --help does
    # and the check itself fails on a reference that lacks the new command
    assert "newcmd" in _missing(cliref.render(build_parser()), parser)


def test_the_api_reference_has_every_public_module_and_no_private_one(tmp_path):
    apiref = _load("apiref")
    names = apiref.write_pages(tmp_path)
    assert names[0] == "platvib"
    # a module shadowed in its package by a function of the same name is still a module page
    assert {"platvib.apps.identify.fit", "platvib.cli.main", "platvib.analysis.frf"} <= set(names)
    assert not [n for n in names if any(part.startswith("_") for part in n.split("."))]
    assert sorted(p.stem for p in tmp_path.glob("*.rst")) == names
    page = (tmp_path / "platvib.apps.identify.rst").read_text()
    assert ".. automodule:: platvib.apps.identify\n" in page
    assert "   platvib.apps.identify.fit\n" in page  # listed under its package


def test_docstring_bars_are_escaped_outside_code():
    escape = _load("docstrings").escape_bars
    assert escape("the true peak of |H| over the band") == r"the true peak of \|H\| over the band"
    assert escape("``|x|`` and :math:`|y|` stay") == "``|x|`` and :math:`|y|` stay"
    assert escape("+---+---+") == "+---+---+"
    assert escape("| a | b |") == "| a | b |"  # a table row
    assert escape(r"already \| escaped") == r"already \| escaped"
