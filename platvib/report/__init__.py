"""Interactive HTML reports (Plotly): one self-contained file per command's ``--html``.

The presentation layer beside :mod:`platvib.plot` (it imports model, analysis and apps,
never cli). :class:`Report` (``platvib.report.page``) assembles a page; the figures are in
``platvib.report.figures``; each command's page is in ``platvib.report.pages``. Plotly is
imported only when a report is made.
"""

from __future__ import annotations

import importlib

__all__ = ["Report", "analyze_report", "modes_report", "simple_report"]

_EXPORTS = {
    "Report": "platvib.report.page",
    "analyze_report": "platvib.report.pages",
    "modes_report": "platvib.report.pages",
    "simple_report": "platvib.report.pages",
}


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'platvib.report' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
