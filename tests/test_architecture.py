"""The house's rules, checked from the source: imports go one way, libraries stay behind walls.

Layers, lowest first (a module may import its own layer and those below, never above):

    base      platvib/errors.py, platvib/constants.py, platvib/csvread.py, platvib/fileio.py,
              platvib/textsafe.py, platvib/__init__.py
    model     platvib/model/
    analysis  platvib/analysis/
    apps      platvib/apps/, the topic front doors platvib/control.py, estimation.py,
              identify.py, modal.py, move.py (thin re-exports of platvib/apps/)
    present   platvib/plot/, platvib/report/
    cli       platvib/cli/, platvib/__main__.py

Every import counts, function-level and TYPE_CHECKING ones included; only the lazy
re-exports inside ``platvib/__init__.py``'s ``__getattr__`` are exempt (they are the public
front door). Import cycles between modules are refused too, whatever their layers.

The checker is a set of functions of a source tree, so that it is also run on synthetic bad
trees (``tmp_path``) where it must find each kind of breach.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

import pytest
from _sources import parsed, source

import platvib

ROOT = Path(platvib.__file__).resolve().parent
LAYERS = ("base", "model", "analysis", "apps", "present", "cli")
_TOP = {
    "errors": "base",
    "constants": "base",
    "csvread": "base",
    "fileio": "base",
    "textsafe": "base",
    "__init__": "base",
    "control": "apps",
    "estimation": "apps",
    "identify": "apps",
    "modal": "apps",
    "move": "apps",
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


def module_name(path: Path, root: Path = ROOT) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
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


def all_modules(root: Path = ROOT) -> dict[str, Path]:
    return {module_name(p, root): p for p in sorted(root.rglob("*.py"))}


MODULES = all_modules()


def _resolve(module: str, node: ast.ImportFrom, modules: dict[str, Path]) -> str:
    if node.level == 0:
        return node.module or ""
    is_pkg = modules[module].name == "__init__.py"
    base = module.split(".")
    base = base if is_pkg else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _lazy(node: ast.AST) -> bool:
    """A module's ``__getattr__``: the top-level package's lazy re-exports are exempt."""
    return isinstance(node, ast.FunctionDef) and node.name == "__getattr__"


#: imports_of's answers by (module, file, modification time): the graph checks share them.
_IMPORTS: dict[tuple[str, str, int], list[tuple[str, int]]] = {}


def imports_of(module: str, modules: dict[str, Path] = MODULES) -> list[tuple[str, int]]:
    """``(imported module, line)`` of every import in the module, nested ones included."""
    path = modules[module]
    key = (module, str(path), path.stat().st_mtime_ns)
    if modules is MODULES and key in _IMPORTS:
        return list(_IMPORTS[key])
    found: list[tuple[str, int]] = []
    exemptible = module == "platvib"
    todo: list[tuple[ast.AST, bool]] = [(parsed(path), False)]  # (node, inside __getattr__)
    while todo:
        node, exempt = todo.pop()
        if isinstance(node, ast.Import) and not exempt:
            found.extend((alias.name, node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and not exempt:
            target = _resolve(module, node, modules)
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.append((sub if sub in modules else target, node.lineno))
        inner = exempt or (exemptible and _lazy(node))
        todo.extend((child, inner) for child in ast.iter_child_nodes(node))
    found.sort(key=lambda item: item[1])
    if modules is MODULES:
        _IMPORTS[key] = list(found)
    return found


def internal_edges(modules: dict[str, Path] = MODULES) -> dict[str, set[str]]:
    edges: dict[str, set[str]] = {m: set() for m in modules}
    for module in modules:
        for target, _ in imports_of(module, modules):
            if target == "platvib" or target.startswith("platvib."):
                # importing platvib.a.b runs platvib.a's __init__ too: the edge is to the module
                edges[module].add(target if target in modules else target.rsplit(".", 1)[0])
    return edges


def test_every_module_has_a_layer() -> None:
    for module in MODULES:
        assert layer_of(module) in LAYERS


def upward_imports(modules: dict[str, Path] = MODULES) -> list[str]:
    """``FILE:LINE: ...`` of every import of a higher layer."""
    bad = []
    for module, path in modules.items():
        here = LAYERS.index(layer_of(module))
        for target, line in imports_of(module, modules):
            if target == "platvib" or not target.startswith("platvib."):
                continue
            there = LAYERS.index(layer_of(target))
            if there > here:
                bad.append(
                    f"{path.name}:{line}: {module} ({LAYERS[here]}) imports {target} "
                    f"({LAYERS[there]})"
                )
    return bad


def test_no_upward_import() -> None:
    bad = upward_imports()
    assert not bad, "upward imports:\n" + "\n".join(bad)


def import_cycles(modules: dict[str, Path] = MODULES) -> list[list[str]]:
    """The import cycles (strongly connected components), each as sorted module names."""
    edges = internal_edges(modules)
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
            if w not in modules:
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

    for v in sorted(modules):
        if v not in index:
            strongconnect(v)
    return cycles


def test_no_import_cycle() -> None:
    cycles = import_cycles()
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def wall_breaches(library: str, modules: dict[str, Path] = MODULES) -> list[str]:
    """``MODULE:LINE`` of every import of ``library`` outside its :data:`WALLS`."""
    allowed = WALLS[library]
    return [
        f"{module}:{line}"
        for module in modules
        for target, line in imports_of(module, modules)
        if (target == library or target.startswith(library + "."))
        and not any(module == a or module.startswith(a + ".") for a in allowed)
    ]


@pytest.mark.parametrize("library", sorted(WALLS))
def test_libraries_stay_behind_their_walls(library: str) -> None:
    bad = wall_breaches(library)
    assert not bad, f"{library} imported outside {WALLS[library]}: {bad}"


# --------------------------------------------------------------------------- the checker fails


def _tree(tmp_path: Path, files: dict[str, str]) -> dict[str, Path]:
    """A synthetic ``platvib`` package under ``tmp_path`` (every package gets an __init__)."""
    root = tmp_path / "platvib"
    for rel in ["__init__.py", *files]:
        path = root / rel
        for parent in reversed(path.relative_to(root).parents[:-1]):
            (root / parent).mkdir(parents=True, exist_ok=True)
            (root / parent / "__init__.py").touch()
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(files.get(rel, ""))
    return all_modules(root)


_CLEAN = {
    "errors.py": "",
    "model/spec.py": "from platvib.errors import PlatvibError\n",
    "analysis/linear.py": "import pinocchio\nfrom platvib.model import spec\n",
    "plot/figs.py": "import matplotlib\nfrom platvib.analysis.linear import x\n",
    "cli/main.py": "from platvib.plot.figs import f\n",
}


def test_the_checker_passes_a_clean_tree(tmp_path: Path) -> None:
    modules = _tree(tmp_path, _CLEAN)
    assert "platvib.analysis.linear" in modules
    assert upward_imports(modules) == [] and import_cycles(modules) == []
    assert wall_breaches("pinocchio", modules) == wall_breaches("matplotlib", modules) == []


@pytest.mark.parametrize(
    "source",
    [
        "from platvib.cli.main import main\n",  # module level
        "def f():\n    from platvib.cli import main\n",  # inside a function
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import platvib.cli.main\n",
        "from ..cli.main import main\n",  # relative
        "from ..apps import sweep\n",  # a layer above, not only the top
    ],
)
def test_the_checker_finds_an_upward_import(tmp_path: Path, source: str) -> None:
    modules = _tree(tmp_path, {**_CLEAN, "apps/sweep.py": "", "model/bad.py": source})
    bad = upward_imports(modules)
    assert len(bad) == 1 and "platvib.model.bad (model) imports platvib." in bad[0]


def test_the_checker_finds_a_cycle(tmp_path: Path) -> None:
    modules = _tree(
        tmp_path,
        {
            **_CLEAN,
            "analysis/a.py": "from platvib.analysis import b\n",
            "analysis/b.py": "def f():\n    from platvib.analysis.a import g\n",
        },
    )
    assert import_cycles(modules) == [["platvib.analysis.a", "platvib.analysis.b"]]
    assert upward_imports(modules) == []  # one layer: only the cycle is wrong


def test_the_checker_finds_a_library_outside_its_wall(tmp_path: Path) -> None:
    modules = _tree(
        tmp_path,
        {
            **_CLEAN,
            "analysis/draw.py": "def f():\n    import matplotlib.pyplot as plt\n",
            "cli/run.py": "from pinocchio import buildModelFromUrdf\n",
        },
    )
    assert wall_breaches("matplotlib", modules) == ["platvib.analysis.draw:2"]
    assert wall_breaches("pinocchio", modules) == ["platvib.cli.run:1"]


def test_the_front_door_is_the_only_exemption(tmp_path: Path) -> None:
    lazy = "def __getattr__(name):\n    from platvib.cli import main\n"
    modules = _tree(tmp_path, {**_CLEAN, "model/__init__.py": lazy})
    assert len(upward_imports(modules)) == 1  # model/__init__'s __getattr__ is not exempt
    root = tmp_path / "platvib"
    (root / "model" / "__init__.py").write_text("")
    (root / "__init__.py").write_text(lazy)
    assert upward_imports(all_modules(root)) == []  # platvib/__init__'s is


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
    return any(
        isinstance(t, ast.Name) and t.id == "__all__"
        for node in parsed(path).body
        if isinstance(node, (ast.Assign, ast.AnnAssign))
        for t in (node.targets if isinstance(node, ast.Assign) else [node.target])
    )


def test_public_modules_declare_all() -> None:
    missing, done = [], []
    for module, path in MODULES.items():
        parts = module.split(".")
        if any(p.startswith("_") for p in parts[1:]):
            continue  # private modules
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
        out[rel] = len(source(path).splitlines())
        for node in ast.walk(parsed(path)):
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
