"""The API reference's pages, one per public module, written at build time.

Every module of the ``platvib`` package whose dotted name has no component starting with
``_`` gets ``api/_generated/<module>.rst``: an ``automodule`` of the members defined in it
(``ignore-module-all``: a name a package re-exports is documented once, where it is defined)
and a table of contents of its submodules. The modules are found by walking the package, so a
module added, renamed or made private changes the reference on the next build.

Not ``autosummary``: it resolves ``platvib.apps.identify.fit`` by attribute access, which
finds the function ``fit`` the package re-exports, not the module of that name, and would
document the function in place of the module.
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path


def public_modules(package: str = "platvib") -> list[str]:
    """Dotted names of the public modules of ``package``, itself first, sorted."""
    root = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(root.__path__, prefix=f"{package}."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return sorted(names)


def page(name: str, children: list[str]) -> str:
    """The reStructuredText of module ``name``'s page."""
    lines = [name, "=" * len(name), "", f".. automodule:: {name}", "   :members:"]
    lines += ["   :ignore-module-all:", ""]
    if children:
        lines += [".. rubric:: Modules", "", ".. toctree::", "   :maxdepth: 1", ""]
        lines += [f"   {child}" for child in children]
        lines.append("")
    return "\n".join(lines)


def write_pages(target: Path, package: str = "platvib") -> list[str]:
    """Write one page per public module into ``target`` (stale pages removed)."""
    names = public_modules(package)
    target.mkdir(parents=True, exist_ok=True)
    wanted = set()
    for name in names:
        depth = name.count(".") + 1
        children = [n for n in names if n.startswith(name + ".") and n.count(".") + 1 == depth + 1]
        path = target / f"{name}.rst"
        wanted.add(path.name)
        text = page(name, children)
        if not path.exists() or path.read_text() != text:  # unchanged pages are not re-read
            path.write_text(text)
    for stale in target.glob("*.rst"):
        if stale.name not in wanted:
            stale.unlink()
    return names


def setup(app):
    def generate(app):
        write_pages(Path(app.srcdir) / "api" / "_generated")

    app.connect("builder-inited", generate)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
