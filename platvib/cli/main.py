"""The ``platvib`` command line: a thin face over the Python API.

Each command lives in ``platvib.cli.<name>`` and provides
``register(subparsers)``; registration imports nothing heavy, so that a command
pays only for the libraries it uses. User errors (:class:`PlatvibError`, bad
arguments) become one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings

from platvib.errors import PlatvibError

__all__ = ["build_parser", "main"]

# platvib's matrices are small (tens of DOFs): a BLAS thread pool only costs time, many times
# over on a shared machine (a 10 s record's frequency fit went from 1 s to 20 s with
# OpenBLAS's default pool). Set before numpy is imported; the user's own setting wins.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

#: Command modules, in the order ``platvib --help`` lists them.
_COMMANDS = (
    "analyze",
    "modes",
    "frf",
    "urdf",
    "sweep",
    "map",
    "isolate",
    "verify",
    "estimate",
    "identify",
    "control",
    "statespace",
    "move",
    "modal",
)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2."""

    def _get_values(self, action, arg_strings):  # type: ignore[override]
        # argparse drops a value "--" (FLAG=--) and hands the flag an empty list
        if action.option_strings and action.nargs in (None, "?") and arg_strings == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected a value, got '--'")
        return super()._get_values(action, arg_strings)

    def error(self, message: str):  # type: ignore[override]
        if "expected one argument" in message:
            flag = message.split(":")[0].replace("argument", "").strip().split("/")[-1]
            message += (
                f" (a value that starts with '-' must be joined to its flag: write {flag}=-0.1,...)"
            )
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available command."""
    from platvib import __version__

    parser = _Parser(
        prog="platvib",
        description="Vibration analysis of mobile manipulators (platform + isolator + serial arm).",
    )
    parser.add_argument("--version", action="version", version=f"platvib {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in _COMMANDS:
        try:
            module = importlib.import_module(f"platvib.cli.{name}")
        except ModuleNotFoundError as exc:  # a command not built yet
            if exc.name == f"platvib.cli.{name}":
                continue
            raise
        module.register(sub)
    for choice in sub.choices.values():  # docstrings are RST; help text is plain
        if choice.description:
            choice.description = choice.description.replace("``", "")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    from platvib.cli.common import _WARNINGS, held_warnings
    from platvib.cli.flags import error_line, to_flags

    _WARNINGS.clear()  # one command per call (tests call main() many times in one process)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    caught: list[warnings.WarningMessage] = []
    held: list[str] = []
    from platvib.report.command import COMMAND_ARGV

    token = COMMAND_ARGV.set(list(sys.argv[1:] if argv is None else argv))
    try:
        # warnings wait for the outcome: an error is one line, not numpy's RuntimeWarnings, a
        # URDF's data warnings or sanity warnings first; a command that succeeds shows them
        with warnings.catch_warnings(record=True) as caught, held_warnings() as held:
            status = args.func(args)
    except PlatvibError as exc:  # the library names parameters; the line names flags
        sys.stderr.write(f"platvib {args.command}: error: {error_line(exc)}\n")
        return 2
    except BrokenPipeError:  # stdout closed early (e.g. | head): not an error
        return 0
    except OSError as exc:  # a file the user named cannot be read or written
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        sys.stderr.write(f"platvib {args.command}: error: {where}{exc.strerror or exc}\n")
        return 2
    except MemoryError:
        sys.stderr.write(f"platvib {args.command}: error: out of memory: ask for less\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"platvib {args.command}: interrupted\n")
        return 130
    finally:
        COMMAND_ARGV.reset(token)
    if not status:
        sys.stderr.write(to_flags("".join(held)))
        for w in caught:
            text = to_flags(str(w.message))
            warnings.showwarning(text, w.category, w.filename, w.lineno, w.file, w.line)
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
