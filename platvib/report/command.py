"""The command a report was made by, for its provenance table (no import beyond the stdlib:
the command line sets it for every command)."""

from __future__ import annotations

import contextvars
from collections.abc import Sequence

__all__ = ["COMMAND_ARGV"]

#: The arguments of the command running now, set by the command line's ``main(argv)`` for
#: the length of one command: a report made by ``main([...])`` called from Python (a
#: notebook, a test, a worker process) shows that command, not the interpreter's argv.
COMMAND_ARGV: contextvars.ContextVar[Sequence[str] | None] = contextvars.ContextVar(
    "platvib_command_argv", default=None
)
