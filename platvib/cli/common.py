"""Shared argument handling of the commands (light: imports nothing heavy).

Also the commands' sanity warnings: :func:`warn` prints one line on stderr and keeps it, and
:func:`emit_json` adds every kept line to the document's ``warnings`` list.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from typing import Any

from platvib.cli.flags import to_flags
from platvib.errors import ArgumentError, ConfigurationError
from platvib.textsafe import terminal

__all__ = [
    "add_alias",
    "add_deprecated",
    "MAX_SAG_LIMIT_M",
    "add_frequency_args",
    "add_json_arg",
    "add_model_args",
    "add_model_name",
    "check_linear",
    "emit_json",
    "info",
    "load",
    "metres_at_most",
    "parse_floats",
    "warn",
]

#: Largest --max-sag an isolator of a mobile platform can mean [m]; more is a unit slip.
MAX_SAG_LIMIT_M = 0.5


def metres_at_most(maximum: float, what: str):
    """An argparse type: a positive finite length [m] at most ``maximum`` (a value in mm
    refused with the question it raises: "a sag limit of 20 m?")."""

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a length [m], got {text!r}") from None
        if not (math.isfinite(x) and x > 0):
            raise argparse.ArgumentTypeError(f"expected a positive length [m], got {text!r}")
        if x > maximum:
            raise argparse.ArgumentTypeError(
                f"a {what} of {x:g} m? (in metres, at most {maximum:g}: write 0.02 for 20 mm)"
            )
        return x

    return parse


def add_alias(parser, old: str, new: str) -> None:
    """Keep an old spelling of a flag working: ``old`` is ``new`` (the same action: same
    destination, value and required-ness), hidden from ``--help``, and says in one line that
    ``new`` is the spelling now.

    Args:
        parser: The parser (or argument group) that holds ``new``.
        old: The old spelling (e.g. ``"--output"``).
        new: The new one (e.g. ``"--out"``), already added.
    """
    target = parser._option_string_actions[new]
    if not hasattr(target, "deprecated_spellings"):
        base = type(target)

        class _Aliased(base):  # type: ignore[misc, valid-type]
            def __call__(self, p, namespace, values, option_string=None):
                if option_string in self.deprecated_spellings:
                    _say_deprecated(p, option_string, self.deprecated_spellings[option_string])
                super().__call__(p, namespace, values, option_string)

        target.__class__ = _Aliased
        target.deprecated_spellings = {}
    target.deprecated_spellings[old] = new
    parser._option_string_actions[old] = target  # parsed as the new one; not in the help


def _say_deprecated(parser, old: str, new: str) -> None:
    # a subcommand parses into a namespace of its own: its name is in its prog
    warn(argparse.Namespace(command=parser.prog.split()[-1]), f"{old} is deprecated: use {new}")


def add_deprecated(
    parser, old: str, new: str, *, dest: str, default: Any = argparse.SUPPRESS, **kw
) -> None:
    """A hidden flag ``old`` with no new flag of its own (e.g. ``--model`` for the MODEL
    argument): says "``old`` is deprecated: use ``new``" and stores its value in ``dest``.

    Args:
        parser: The parser or argument group.
        old: The old flag.
        new: What to write instead (a flag, or words such as ``"MODEL (the first argument)"``).
        dest: The destination of the value.
        default: The default of ``dest`` (default: left to the new flag).
        kw: ``type`` and ``metavar`` of the value.
    """

    class _Deprecated(argparse.Action):
        def __call__(self, p, namespace, values, option_string=None):
            _say_deprecated(p, option_string or old, new)
            setattr(namespace, self.dest, values)

    parser.add_argument(
        old, dest=dest, action=_Deprecated, default=default, help=argparse.SUPPRESS, **kw
    )


#: Warnings said by this process's command, in order (each printed once on stderr).
_WARNINGS: list[str] = []


def add_model_name(parser: argparse.ArgumentParser) -> None:
    """The MODEL positional: a built-in name or a path, default ``paper``."""
    parser.add_argument(
        "model",
        nargs="?",
        default="paper",
        metavar="MODEL",
        help="built-in model name or path to a model file (default: paper)",
    )


def add_model_args(parser: argparse.ArgumentParser, *, model: bool = True) -> None:
    """The flags every model command takes: MODEL, --config/--q, --rigid, --no-gravity, --json."""
    if model:
        add_model_name(parser)
    parser.add_argument(
        "--config", metavar="NAME", help="named arm configuration of the model (default: 'default')"
    )
    parser.add_argument(
        "--q",
        metavar="V1,V2,...",
        help="arm joint values [rad or m], comma separated (write --q=-1.2,0.5)",
    )
    parser.add_argument(
        "--rigid", action="store_true", help="drop the isolator (Table I model: rigid wheels)"
    )
    parser.add_argument(
        "--no-gravity",
        action="store_true",
        help="drop the gravity stiffness (the seed paper's model)",
    )
    parser.add_argument(
        "--payload",
        type=float,
        metavar="KG",
        help="payload mass at the tool [kg], replacing the file's [payload] mass (its CoM and "
        "inertia scaled along), else a point mass at the tool point",
    )
    add_json_arg(parser)


def add_html_arg(parser: argparse.ArgumentParser) -> None:
    """The --html flag: an interactive, self-contained HTML report (platvib.report)."""
    parser.add_argument(
        "--html",
        metavar="FILE.html",
        type=_html_path,
        help="also write an interactive HTML report (one file, opens without a network)",
    )


def write_html(args: argparse.Namespace, page: str, *data: Any, **options: Any) -> None:
    """Write the --html report if asked: ``platvib.report.pages.<page>(*data, **options)``.

    Args:
        args: The parsed arguments (``args.html``: the file, or None).
        page: Name of the page builder in :mod:`platvib.report.pages` (e.g. ``"frf_report"``).
        data: Its positional arguments (what the command computed).
        options: Its keyword arguments.
    """
    if not getattr(args, "html", None):
        return
    import importlib

    build = getattr(importlib.import_module("platvib.report.pages"), page)
    info(args, f"wrote {build(*data, **options).write(args.html)}")


def _html_path(text: str) -> str:
    """Refuse a report name that does not end in .html before any work is done."""
    if not text.lower().endswith((".html", ".htm")):
        raise argparse.ArgumentTypeError(f"an HTML report must end in .html, got {text!r}")
    return text


def add_json_arg(parser: argparse.ArgumentParser) -> None:
    """The --json flag."""
    parser.add_argument(
        "--json", action="store_true", help="print one JSON document on stdout and nothing else"
    )


def add_frequency_args(
    parser: argparse.ArgumentParser,
    *,
    points: int = 100,
    log: bool | None = False,
    what: str = "number of frequencies",
) -> None:
    """The frequency-grid flags: ``--fmin``, ``--fmax``, ``--points`` and (optionally) ``--log``.

    Args:
        parser: The command's parser (or argument group).
        points: Default of ``--points``.
        log: Default grid spacing when a ``--log`` flag is offered (False: linear), or None
            for no ``--log`` flag (the command chooses its own spacing).
        what: What ``--points`` counts, for the help text.
    """
    parser.add_argument("--fmin", type=float, default=1.0, help="lowest frequency [Hz] (default 1)")
    parser.add_argument(
        "--fmax", type=float, default=100.0, help="highest frequency [Hz] (default 100)"
    )
    parser.add_argument("--points", type=int, default=points, help=f"{what} (default {points})")
    if log is not None:
        parser.add_argument("--log", action="store_true", help="logarithmic frequency grid")


def parse_floats(text: str, field: str) -> list[float]:
    """Comma-separated numbers, all finite."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ArgumentError(
            f"expected comma-separated numbers, got {text!r}", field=field
        ) from None
    if not values or not all(math.isfinite(v) for v in values):
        raise ArgumentError(f"expected finite comma-separated numbers, got {text!r}", field=field)
    return values


def load(args: argparse.Namespace):
    """The model spec and arm configuration the arguments name.

    Returns:
        ``(spec, q_arm)`` with the spec already rigid / gravity-free as asked.
    """
    from platvib.model.spec import load_model

    spec = load_model(args.model)
    q = parse_floats(args.q, "--q") if getattr(args, "q", None) else None
    if q is not None and getattr(args, "config", None):
        raise ConfigurationError("give --config or --q, not both", field="--q")
    q_arm = spec.configuration(getattr(args, "config", None), q)
    if getattr(args, "payload", None) is not None:
        from platvib.model.payload import point_payload

        if not (math.isfinite(args.payload) and args.payload >= 0):
            raise ArgumentError(
                f"must be a mass >= 0 [kg], got {args.payload:g}", field="--payload"
            )
        spec = spec.with_payload(point_payload(args.payload, spec.payload))
    if getattr(args, "rigid", False):
        spec = spec.rigid()
    if getattr(args, "no_gravity", False):
        spec = spec.without_gravity()
    from platvib.analysis.sanity import model_warnings

    for line in model_warnings(spec, q_arm):
        warn(args, line)
    return spec, q_arm


def check_linear(args: argparse.Namespace, lin) -> None:
    """Say what is implausible about a linear model (:mod:`platvib.analysis.sanity`).

    Args:
        args: The command's arguments (for the command name).
        lin: The linear model the command analyses.
    """
    from platvib.analysis.sanity import linear_warnings

    for line in linear_warnings(lin):
        warn(args, line)


def warn(args: argparse.Namespace, text: str) -> None:
    """One warning line on stderr (``platvib CMD: warning: ...``), kept for the JSON.

    Args:
        args: The command's arguments (for the command name).
        text: The warning, one line: what is odd and the likely cause.
    """
    # in the command line's words (flags), names shown, never run as escape sequences
    text = terminal(to_flags(text))
    if text in _WARNINGS:
        return
    _WARNINGS.append(text)
    command = getattr(args, "command", None) or "platvib"
    line = f"platvib {command}: warning: {text}\n"
    if _HELD is not None:
        _HELD.append(line)
    else:
        sys.stderr.write(line)


_HELD: list[str] | None = None


@contextlib.contextmanager
def held_warnings():
    """Hold the :func:`warn` lines of a command (``platvib.cli.main`` shows them once it
    succeeds: an error is one line alone); yields the list of held lines."""
    global _HELD
    _HELD = held = []
    try:
        yield held
    finally:
        _HELD = None


def emit_json(doc: Any) -> None:
    """Print one JSON document on stdout (NaN and inf become null).

    A dict gets the ``warnings`` list: its own entries, then every line :func:`warn` said.
    """
    if isinstance(doc, dict):
        own = [to_flags(str(w)) for w in doc.get("warnings", [])]  # the flags, as on stderr
        said = [w for w in _WARNINGS if w not in own and terminal(w) not in map(terminal, own)]
        doc = {**doc, "warnings": [*own, *said]}
    sys.stdout.write(json.dumps(_clean(doc), indent=None, allow_nan=False))
    sys.stdout.write("\n")


def _clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "tolist"):
        return _clean(obj.tolist())
    return obj


def info(args: argparse.Namespace, text: str) -> None:
    """Human-readable text: on stdout normally, on stderr under --json (stdout is JSON only)."""
    stream = sys.stderr if getattr(args, "json", False) else sys.stdout
    text = terminal(text)
    stream.write(text if text.endswith("\n") else text + "\n")
