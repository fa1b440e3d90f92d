"""The manual's command-line reference (docs/_ext/cliref.py) covers the parser it is made from."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import pytest

from platvib.cli.main import build_parser

CLIREF = Path(__file__).resolve().parent.parent / "docs" / "_ext" / "cliref.py"


@pytest.fixture(scope="module")
def cliref():
    spec = importlib.util.spec_from_file_location("cliref", CLIREF)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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
