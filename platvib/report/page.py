"""A self-contained interactive HTML page: Plotly figures, tables with units, provenance.

:class:`Report` collects sections (text, tables, Plotly figures, JSON documents) and writes
one HTML file with Plotly's JavaScript inlined: it opens without a network. Every figure
is a ``<div class="platvib-figure">``; every JSON document the page was built from (for
``analyze``, the ``summary.json``) is embedded verbatim in a
``<script type="application/json">`` element, so a reader (or a test) can check the page
against it.

Example:
    >>> rep = Report("my results", model=spec, q=q)        # doctest: +SKIP
    >>> rep.table(["mode", "f_n [Hz]"], [[1, 3.75]])        # doctest: +SKIP
    >>> rep.figure(plotly_figure, caption="...")            # doctest: +SKIP
    >>> rep.write("report.html")                            # doctest: +SKIP
"""

from __future__ import annotations

import datetime
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from platvib.fileio import atomic_write
from platvib.textsafe import html_text, script_json

__all__ = ["Report", "format_number"]

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1200px;
       color: #222; padding: 0 1em; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em;
     border-bottom: 1px solid #ccc; }
table.platvib-table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
table.platvib-table th, table.platvib-table td { border: 1px solid #ccc;
     padding: 0.2em 0.6em; text-align: right; }
table.platvib-table th { background: #f3f3f3; }
table.platvib-table td.text { text-align: left; }
caption { caption-side: top; text-align: left; font-style: italic; padding: 0.3em 0; }
.platvib-figure { margin: 0.5em 0 1.2em 0; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; font-size: 0.85em; }
p.note { color: #555; font-size: 0.9em; }
"""


def format_number(value: Any, digits: int = 6) -> str:
    """A number as a table shows it: ``digits`` significant digits, NaN as "-".

    Args:
        value: A number (or text, shown as it is).
        digits: Significant digits of a float.
    """
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "-"
        return f"{value:.{digits}g}"
    return str(value)


def _clean(obj: Any) -> Any:
    """JSON-ready data (NaN and inf as null, arrays as lists)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "tolist"):
        return _clean(obj.tolist())
    return obj


def _script_json(doc: Any) -> str:
    """JSON safe inside a <script> element (:func:`platvib.textsafe.script_json`)."""
    return script_json(_clean(doc), allow_nan=False)


class Report:
    """An HTML report under construction.

    Args:
        title: The page title.
        model: The :class:`~platvib.model.spec.ModelSpec` the results come from (its file is
            shown), or None.
        q: The arm configuration, by joint name or in joint order [rad or m].
        command: The command line that made it (shown), or None.
    """

    def __init__(self, title: str, *, model=None, q=None, command: str | None = None):
        self.title = title
        self._parts: list[str] = []
        self._figures = 0
        self._provenance(model, q, command)

    # ------------------------------------------------------------------ sections
    def heading(self, text: str) -> None:
        """A section heading.

        Args:
            text: The heading.
        """
        self._parts.append(f"<h2>{html_text(text)}</h2>")

    def text(self, text: str, *, note: bool = False) -> None:
        """A paragraph (escaped).

        Args:
            text: The paragraph.
            note: Set in the small grey style of notes.
        """
        cls = ' class="note"' if note else ""
        self._parts.append(f"<p{cls}>{html_text(text)}</p>")

    def table(
        self,
        headers: Sequence[str],
        rows: Sequence[Sequence[Any]],
        *,
        caption: str | None = None,
        name: str | None = None,
        digits: int = 6,
    ) -> None:
        """A table; give every numeric column's unit in its header (``"f_n [Hz]"``).

        Args:
            headers: Column headers with units.
            rows: Cells (numbers are shown with ``digits`` significant digits).
            caption: Caption above the table.
            name: ``data-name`` of the table (for tests and scripts).
            digits: Significant digits of floats.
        """
        attr = f' data-name="{html_text(name)}"' if name else ""
        out = [f'<table class="platvib-table"{attr}>']
        if caption:
            out.append(f"<caption>{html_text(caption)}</caption>")
        out.append("<tr>" + "".join(f"<th>{html_text(str(h))}</th>" for h in headers) + "</tr>")
        for row in rows:
            cells = []
            for v in row:
                cls = ' class="text"' if isinstance(v, str) else ""
                cells.append(f"<td{cls}>{html_text(format_number(v, digits))}</td>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        out.append("</table>")
        self._parts.append("\n".join(out))

    def figure(self, fig, *, caption: str | None = None, height: int | None = None) -> str:
        """A Plotly figure (frames and buttons kept); returns its div id.

        Args:
            fig: A ``plotly.graph_objects.Figure``.
            caption: Text under the figure.
            height: Height [px] (default the figure's).
        """
        import plotly.io as pio

        self._figures += 1
        div_id = f"platvib-fig-{self._figures}"
        if height is not None:
            fig.update_layout(height=height)
        body = pio.to_html(
            fig,
            full_html=False,
            include_plotlyjs=False,
            div_id=div_id,
            auto_play=False,
            config={"displaylogo": False, "responsive": True},
        )
        cap = f"<p class='note'>{html_text(caption)}</p>" if caption else ""
        self._parts.append(f'<div class="platvib-figure" data-figure="{div_id}">{body}{cap}</div>')
        return div_id

    def data(self, name: str, doc: Any, *, show: bool = False) -> None:
        """Embed a JSON document verbatim (``<script type="application/json" id=name>``).

        Args:
            name: Its element id (e.g. ``"summary"``).
            doc: JSON-ready data (NaN/inf become null, as in the command's ``--json``).
            show: Also show it, folded, on the page.
        """
        self._parts.append(
            f'<script type="application/json" id="{html_text(name)}">{_script_json(doc)}</script>'
        )
        if show:
            text = json.dumps(_clean(doc), indent=1, allow_nan=False)
            self._parts.append(
                f"<details><summary>{html_text(name)} (JSON)</summary>"
                f"<pre>{html_text(text)}</pre></details>"
            )

    # ------------------------------------------------------------------ output
    def html(self) -> str:
        """The whole page."""
        from plotly.offline import get_plotlyjs

        return (
            "<!DOCTYPE html>\n<html lang='en'>\n<head>\n<meta charset='utf-8'>\n"
            f"<title>{html_text(self.title)}</title>\n<style>{_STYLE}</style>\n"
            f"<script type='text/javascript'>{get_plotlyjs()}</script>\n</head>\n<body>\n"
            f"<h1>{html_text(self.title)}</h1>\n" + "\n".join(self._parts) + "\n</body>\n</html>\n"
        )

    def write(self, path: str | os.PathLike) -> Path:
        """Write the page (the directory is created); returns the path.

        Args:
            path: The ``.html`` file.

        Raises:
            ArgumentError: the file does not end in ``.html`` or ``.htm``.
        """
        from platvib.errors import ArgumentError

        path = Path(path)
        if path.suffix.lower() not in (".html", ".htm"):
            raise ArgumentError("an HTML report must end in .html", file=str(path), field="--html")
        page = self.html()
        with atomic_write(path, "w", encoding="utf-8", field="--html") as fh:
            fh.write(page)
        return path

    # ------------------------------------------------------------------ provenance
    def _provenance(self, model, q, command: str | None) -> None:
        from platvib import __version__

        rows: list[list[Any]] = []
        if command:
            rows.append(["command", command])
        stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        rows.append(["made", f"platvib {__version__}, {stamp}"])
        if model is not None:
            rows += [
                ["model", model.name],
                ["description", model.description or "-"],
                ["file", model.source or "(built in Python)"],
                ["variant", model.variant],
                ["gravity [m/s^2]", model.gravity],
                ["platform motion", model.platform.motion],
            ]
            if q is not None:
                values = q.values() if isinstance(q, dict) else q
                joints = zip(model.joint_names, values)
                rows.append(
                    ["configuration q [rad or m]", ", ".join(f"{n}={v:.6g}" for n, v in joints)]
                )
        self.heading("Where these results come from")
        self.table(["item", "value"], rows, name="provenance")
        text = _model_text(model)
        if text:
            self._parts.append(
                f"<details><summary>the model file</summary><pre>{html_text(text)}</pre></details>"
            )


def _model_text(model) -> str | None:
    """The model file's text, if it was read from one."""
    if model is None or not model.source:
        return None
    from platvib.errors import PlatvibError
    from platvib.model.spec import resolve_model_path

    try:
        return resolve_model_path(model.source).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError, PlatvibError):
        return None
