"""The ``platvib`` command line: a thin face over the Python API (one module per command)."""

from platvib.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
