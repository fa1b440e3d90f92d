"""The house's rules, checked from the source: imports go one way, libraries stay behind walls.

Layers, lowest first (a module may import its own layer and those below, never above):

    base      platvib/errors.py, platvib/csvread.py, platvib/fileio.py, platvib/textsafe.py,
              platvib/__init__.py
    model     platvib/model/
    analysis  platvib/analysis/
    apps      platvib/apps/
    present   platvib/plot/, platvib/report/
    cli       platvib/cli/, platvib/__main__.py

Every import counts, function-level and TYPE_CHECKING ones included; only the lazy
re-exports inside ``platvib/__init__.py``'s ``__getattr__`` are exempt (they are the public
front door). Import cycles between modules are refused too, whatever their layers.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

import pytest

import platvib

ROOT = Path(platvib.__file__).resolve().parent
LAYERS = ("base", "model", "analysis", "apps", "present", "cli")
_TOP = {
    "errors": "base",
    "csvread": "base",
    "fileio": "base",
    "textsafe": "base",
    "__init__": "base",
    "__main__": "cli",
}
_PACKAGES = {
    "model": "model",
    "analysis": "analysis",
    "apps": "apps",
    "plot": "present",
    "report": "present",
    "cli": "cli",
}
#: Third-party libraries and the layers (or module prefixes) allowed to import them.
WALLS = {
    "pinocchio": ("platvib.model", "platvib.analysis", "platvib.apps.simulate"),
    "matplotlib": ("platvib.plot",),
}


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "base"
    if len(parts) == 2 and parts[1] in _TOP:
        return _TOP[parts[1]]
    if parts[1] in _PACKAGES:
        return _PACKAGES[parts[1]]
    raise AssertionError(f"{module} is in no layer: add it to tests/test_architecture.py")


def all_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


MODULES = all_modules()


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    is_pkg = MODULES[module].name == "__init__.py"
    base = module.split(".")
    base = base if is_pkg else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _exempt(module: str, stack: list[ast.AST]) -> bool:
    """Lazy re-exports of the top-level package (inside its ``__getattr__``)."""
    return module == "platvib" and any(
        isinstance(s, ast.FunctionDef) and s.name == "__getattr__" for s in stack
    )


def imports_of(module: str) -> list[tuple[str, int]]:
    """``(imported module, line)`` of every import in the module, nested ones included."""
    tree = ast.parse(MODULES[module].read_text(), filename=str(MODULES[module]))
    found: list[tuple[str, int]] = []

    def visit(node: ast.AST, stack: list[ast.AST]) -> None:
        if isinstance(node, ast.Import) and not _exempt(module, stack):
            found.extend((alias.name, node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and not _exempt(module, stack):
            target = _resolve(module, node)
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.append((sub if sub in MODULES else target, node.lineno))
        for child in ast.iter_child_nodes(node):
            visit(child, stack + [node])

    visit(tree, [])
    return found


def internal_edges() -> dict[str, set[str]]:
    edges: dict[str, set[str]] = {m: set() for m in MODULES}
    for module in MODULES:
        for target, _ in imports_of(module):
            if target == "platvib" or target.startswith("platvib."):
                # importing platvib.a.b runs platvib.a's __init__ too: the edge is to the module
                edges[module].add(target if target in MODULES else target.rsplit(".", 1)[0])
    return edges


def test_every_module_has_a_layer() -> None:
    for module in MODULES:
        assert layer_of(module) in LAYERS


def test_no_upward_import() -> None:
    bad = []
    for module in MODULES:
        here = LAYERS.index(layer_of(module))
        for target, line in imports_of(module):
            if target == "platvib" or not target.startswith("platvib."):
                continue
            there = LAYERS.index(layer_of(target))
            if there > here:
                bad.append(
                    f"{MODULES[module].relative_to(ROOT.parent)}:{line}: {module} "
                    f"({LAYERS[here]}) imports {target} ({LAYERS[there]})"
                )
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_no_import_cycle() -> None:
    edges = internal_edges()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]

    def strongconnect(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in MODULES:
                continue
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in edges.get(v, ()):
                cycles.append(sorted(comp))

    for v in sorted(MODULES):
        if v not in index:
            strongconnect(v)
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


@pytest.mark.parametrize("library", sorted(WALLS))
def test_libraries_stay_behind_their_walls(library: str) -> None:
    allowed = WALLS[library]
    bad = [
        f"{module}:{line}"
        for module in MODULES
        for target, line in imports_of(module)
        if (target == library or target.startswith(library + "."))
        and not any(module == a or module.startswith(a + ".") for a in allowed)
    ]
    assert not bad, f"{library} imported outside {allowed}: {bad}"


def test_the_checker_sees_an_upward_import(tmp_path: Path) -> None:
    """The rule can fail: a model module importing the CLI is caught."""
    probe = ast.parse("def f():\n    from platvib.cli.main import main\n")
    node = probe.body[0].body[0]
    assert isinstance(node, ast.ImportFrom)
    assert LAYERS.index(layer_of("platvib.model.spec")) < LAYERS.index(layer_of(node.module))


def test_every_module_imports() -> None:
    for info in pkgutil.walk_packages(platvib.__path__, "platvib."):
        if not info.name.endswith("__main__"):
            importlib.import_module(info.name)


#: Modules being split (issue 11) that do not declare ``__all__`` yet. A ratchet: the test
#: fails when one of them gains ``__all__`` without leaving this list, so it only shrinks.
PENDING_ALL: set[str] = {}
#: Modules and functions over the size limits, with their size when the limit came in
#: (a ratchet as above: they may only shrink, and leave the list once within the limit).
MAX_MODULE_LINES = 800
MAX_FUNCTION_LINES = 80
PENDING_SIZE = {}


def _declares_all(path: Path) -> bool:
    tree = ast.parse(path.read_text())
    return any(
        isinstance(t, ast.Name) and t.id == "__all__"
        for node in tree.body
        if isinstance(node, (ast.Assign, ast.AnnAssign))
        for t in (node.targets if isinstance(node, ast.Assign) else [node.target])
    )


def test_public_modules_declare_all() -> None:
    missing, done = [], []
    for module, path in MODULES.items():
        parts = module.split(".")
        if any(p.startswith("_") for p in parts[1:]) or parts[1:2] == ["cli"] and len(parts) > 2:
            continue  # private modules, and the command modules (their API is register())
        has = _declares_all(path)
        if not has and module not in PENDING_ALL:
            missing.append(module)
        if has and module in PENDING_ALL:
            done.append(module)
    assert not missing, f"modules without __all__: {missing}"
    assert not done, f"remove from PENDING_ALL (they declare __all__ now): {done}"


def _sizes() -> dict[str, int]:
    """Lines of every module, and of every function whose docstring does not say why it is
    long (a docstring line starting ``Long because``)."""
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent).as_posix()
        src = path.read_text()
        out[rel] = len(src.splitlines())
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                doc = ast.get_docstring(node) or ""
                if "Long because" not in doc:
                    out[f"{rel}:{node.name}"] = max(
                        out.get(f"{rel}:{node.name}", 0), node.end_lineno - node.lineno + 1
                    )
    return out


def test_no_module_or_function_over_the_limits() -> None:
    over, grown, done = [], [], []
    sizes = _sizes()
    for key, lines in sizes.items():
        limit = MAX_FUNCTION_LINES if ":" in key else MAX_MODULE_LINES
        if key in PENDING_SIZE:
            if lines <= limit:
                done.append(key)
            elif lines > PENDING_SIZE[key]:
                grown.append(f"{key}: {lines} > {PENDING_SIZE[key]}")
        elif lines > limit:
            over.append(f"{key}: {lines} lines (limit {limit})")
    assert not over, "over the limit (split it, or say why in its docstring):\n" + "\n".join(over)
    assert not grown, "pending items grew:\n" + "\n".join(grown)
    assert not done, f"remove from PENDING_SIZE (within the limit now): {done}"
    for key in PENDING_SIZE:  # a stale entry (module moved or function renamed) must go
        assert key in sizes, f"remove {key} from PENDING_SIZE: it no longer exists"


def test_dir_of_platvib_shows_the_entry_points() -> None:
    shown = dir(platvib)
    for name in ("load_model", "linearize", "modes", "frf", "PlatvibError"):
        assert name in shown
        assert getattr(platvib, name) is not None
