"""Shared argument handling of the commands (light: imports nothing heavy)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from platvib.errors import ArgumentError, ConfigurationError


def add_model_args(parser: argparse.ArgumentParser, *, model: bool = True) -> None:
    """The flags every model command takes: MODEL, --config/--q, --rigid, --no-gravity, --json."""
    if model:
        parser.add_argument(
            "model",
            nargs="?",
            default="paper",
            metavar="MODEL",
            help="built-in model name or path to a model file (default: paper)",
        )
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
    if getattr(args, "rigid", False):
        spec = spec.rigid()
    if getattr(args, "no_gravity", False):
        spec = spec.without_gravity()
    return spec, q_arm


def emit_json(doc: Any) -> None:
    """Print one JSON document on stdout (NaN and inf become null)."""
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
    stream.write(text if text.endswith("\n") else text + "\n")
