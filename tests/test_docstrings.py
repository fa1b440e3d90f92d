"""Every public function and method documents every argument (Google style ``Args:``).

Public means: named in its module's ``__all__`` (methods: not starting with ``_``), in a module
that is not private and not a command module of the CLI (their API is ``register()``).
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import platvib

ROOT = Path(platvib.__file__).resolve().parent

#: Modules whose docstrings do not cover every argument yet. A ratchet: a module leaves the
#: list when it is complete (the test fails while a complete module is still listed).
PENDING: set[str] = set()


def public_modules() -> list[str]:
    out = []
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if any(p.startswith("_") for p in parts[1:]) or (len(parts) > 2 and parts[1] == "cli"):
            continue
        out.append(".".join(parts))
    return out


def undocumented(module: str) -> list[str]:
    """``qualname: argument`` for every argument a public callable's docstring misses."""
    mod = importlib.import_module(module)
    missing = []

    def check(obj, qual: str) -> None:
        try:
            sig = inspect.signature(obj)
        except (TypeError, ValueError):
            return
        doc = inspect.getdoc(obj) or ""
        for p in sig.parameters.values():
            if p.name in ("self", "cls") or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            if not re.search(rf"^\s*\**{re.escape(p.name)}\b[^\n]*:", doc, re.M):
                missing.append(f"{qual}: {p.name}")

    for name in getattr(mod, "__all__", []):
        obj = getattr(mod, name, None)
        if obj is None or getattr(obj, "__module__", None) != module:
            continue  # re-exported: checked where it is defined
        if inspect.isfunction(obj):
            check(obj, f"{module}.{name}")
        elif inspect.isclass(obj):
            for attr, value in vars(obj).items():
                if not attr.startswith("_") and inspect.isfunction(value):
                    check(value, f"{module}.{name}.{attr}")
    return missing


def test_every_public_argument_is_documented() -> None:
    missing, complete = [], []
    for module in public_modules():
        gaps = undocumented(module)
        if module in PENDING:
            if not gaps:
                complete.append(module)
        else:
            missing.extend(gaps)
    assert not missing, "arguments without a docstring entry:\n" + "\n".join(missing)
    assert not complete, f"remove from PENDING (documented now): {complete}"


def test_the_check_finds_a_gap() -> None:
    def f(stiffness: float, mass: float) -> float:
        """Something.

        Args:
            stiffness: Stiffness [N/m].
        """
        return stiffness / mass

    import types

    mod = types.ModuleType("probe")
    mod.__all__ = ["f"]
    f.__module__ = "probe"
    mod.f = f
    import sys

    sys.modules["probe"] = mod
    try:
        assert undocumented("probe") == ["probe.f: mass"]
    finally:
        del sys.modules["probe"]
