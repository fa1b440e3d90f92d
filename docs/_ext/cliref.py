"""The command-line reference, generated from the argparse parsers at build time.

``render(parser)`` turns ``platvib.cli.main.build_parser()`` into reStructuredText: one
section per subcommand with its usage, its description and every flag of every argument
group (choices and defaults from the parser itself). The ``platvib-cli`` directive inserts
that text, so the reference is rebuilt from the code on every build and cannot drift.
``tests/test_docs_cli.py`` checks that it names every subcommand and every flag.
"""

from __future__ import annotations

import argparse
import re

_SPECIAL = re.compile(r"([\\`*|_\[\]<>])")


def escape(text: str) -> str:
    """Escape reStructuredText markup in plain help text (``*``, backquotes, ``|``, ``_``)."""
    return _SPECIAL.sub(r"\\\1", text)


def _literal(text: str) -> str:
    # ``...`` cannot hold a backquote; platvib's flags and metavars never contain one
    return f"``{text}``"


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _invocation(action: argparse.Action) -> str:
    if not action.option_strings:
        return _literal(action.metavar or action.dest)
    if action.nargs == 0:
        return ", ".join(_literal(flag) for flag in action.option_strings)
    metavar = action.metavar or action.dest.upper()
    if isinstance(metavar, tuple):
        metavar = " ".join(metavar)
    return ", ".join(_literal(f"{flag} {metavar}") for flag in action.option_strings)


def _help(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    if action.help is None:
        return ""
    return parser._get_formatter()._expand_help(action)


def _paragraphs(text: str) -> list[str]:
    blocks = [" ".join(block.split()) for block in re.split(r"\n\s*\n", text.strip())]
    return [escape(block) for block in blocks if block]


def _options(parser: argparse.ArgumentParser) -> list[str]:
    lines: list[str] = []
    exclusive = {
        id(action): group
        for group in parser._mutually_exclusive_groups
        for action in group._group_actions
    }
    for group in parser._action_groups:
        actions = [a for a in group._group_actions if a.help != argparse.SUPPRESS]
        if not actions:
            continue
        lines += [f"**{escape(group.title.capitalize())}**", ""]
        if group.description:
            lines += [escape(" ".join(group.description.split())), ""]
        for action in actions:
            lines.append(_invocation(action))
            text = escape(" ".join(_help(parser, action).split()))
            notes = []
            if action.choices is not None and not isinstance(action.choices, dict):
                notes.append("one of " + ", ".join(_literal(str(c)) for c in action.choices))
            if action.required and action.option_strings:
                notes.append("required")
            if id(action) in exclusive:
                others = [
                    "/".join(a.option_strings) or a.dest
                    for a in exclusive[id(action)]._group_actions
                    if a is not action
                ]
                kind = "exactly one of" if exclusive[id(action)].required else "at most one of"
                notes.append(kind + " this and " + ", ".join(_literal(o) for o in others))
            body = " ".join(
                part for part in [text, "(" + "; ".join(notes) + ")" if notes else ""] if part
            )
            lines += ["   " + (body or "\\"), ""]
    return lines


def render(parser: argparse.ArgumentParser) -> str:
    """The reStructuredText reference of ``parser`` and each of its subcommands."""
    lines: list[str] = []
    commands = _subcommands(parser)
    lines += ["Every command at a glance:", ""]
    for name, sub in commands.items():
        first = (sub.description or "").strip().splitlines()[0] if sub.description else ""
        summary = first.split(":", 1)[1].strip() if ":" in first else first
        lines.append(f"- :ref:`platvib {name} <cli-{name}>`: {escape(summary)}")
    lines += ["", ".. code-block:: text", ""]
    lines += ["   " + line for line in parser.format_usage().rstrip().splitlines()]
    lines.append("")
    lines += _options(parser)
    for name, sub in commands.items():
        title = f"platvib {name}"
        lines += [f".. _cli-{name}:", "", title, "-" * len(title), ""]
        lines += [".. code-block:: text", ""]
        lines += ["   " + line for line in sub.format_usage().rstrip().splitlines()]
        lines.append("")
        description = sub.description or ""
        if description.startswith(f"platvib {name}:"):
            description = description[len(f"platvib {name}:") :]
        for paragraph in _paragraphs(description):
            lines += [paragraph, ""]
        lines += _options(sub)
        if sub.epilog:
            lines += _paragraphs(sub.epilog) + [""]
    return "\n".join(lines) + "\n"


def setup(app):  # the Sphinx extension
    from docutils.parsers.rst import Directive
    from docutils.statemachine import StringList
    from sphinx.util.nodes import nested_parse_with_titles

    class PlatvibCli(Directive):
        """``.. platvib-cli::``: the reference of ``platvib.cli.main.build_parser()``."""

        def run(self):
            from docutils import nodes

            from platvib.cli.main import build_parser

            text = render(build_parser())
            container = nodes.Element()
            nested_parse_with_titles(self.state, StringList(text.splitlines(), "cli"), container)
            return container.children

    app.add_directive("platvib-cli", PlatvibCli)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
