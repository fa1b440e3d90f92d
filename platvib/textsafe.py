"""Names are text, never markup or control codes: escaping for each place a name is shown.

A model, configuration, joint or CSV column name comes from the user's files and may hold
anything. Every place platvib shows one escapes it for that target here, in one module:

- :func:`terminal`: control characters (escape sequences that retitle or clear a terminal,
  carriage returns that overwrite a line, bidirectional overrides) become visible escapes;
- :func:`html_text`: text in an HTML page (``<``, ``>``, ``&``, quotes);
- :func:`script_json`: JSON embedded in an HTML ``<script>`` element (``<``, ``>``, ``&``
  and U+2028/U+2029 as ``\\uXXXX``, so that no ``</script>`` or ``<!--`` ends or changes it);
- :func:`xml_quoted`: an XML attribute value with its quotes (URDF), control characters
  refused by XML dropped to visible escapes.
"""

from __future__ import annotations

import html
import json
import re
from typing import Any

__all__ = ["html_text", "script_json", "terminal", "xml_quoted"]

#: C0 and C1 controls, DEL, and the Unicode bidirectional and line/paragraph separators.
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")
_CONTROL_HTML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")
_CONTROL_ALL = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def _escape(match: re.Match) -> str:
    code = ord(match.group())
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def terminal(text: Any, *, lines: bool = True) -> str:
    """Text safe to write to a terminal: every control character shown as ``\\xNN``.

    Args:
        text: The text (anything: ``str()`` of it).
        lines: Keep newlines and tabs (a multi-line message); False escapes them too (a
            single name).
    """
    pattern = _CONTROL if lines else _CONTROL_ALL
    return pattern.sub(_escape, str(text))


def html_text(text: Any) -> str:
    """Text (or an attribute value) in an HTML page, control characters made visible (line
    ends kept: a page shows a carriage return as a line end, a terminal would overwrite).

    Args:
        text: The text (anything: ``str()`` of it).
    """
    return html.escape(_CONTROL_HTML.sub(_escape, str(text)), quote=True)


_SCRIPT = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026", "\u2028": "\\u2028", "\u2029": "\\u2029"}


def script_json(doc: Any, **dumps: Any) -> str:
    """``json.dumps(doc)`` safe inside an HTML ``<script>`` element (still the same JSON).

    Args:
        doc: JSON-ready data.
        dumps: Options of :func:`json.dumps` (e.g. ``allow_nan=False``).
    """
    text = json.dumps(doc, **dumps)
    return re.sub("[<>&\u2028\u2029]", lambda m: _SCRIPT[m.group()], text)


def _xml_attr(text: Any) -> str:
    """An XML attribute value: ``&``, ``<``, ``>`` and quotes escaped, controls made visible.

    Args:
        text: The value (anything: ``str()`` of it).
    """
    return html.escape(terminal(text, lines=False), quote=True)


def xml_quoted(text: Any) -> str:
    """An XML attribute value with its double quotes: ``name=`` + this (the URDF writer).

    Args:
        text: The value (anything: ``str()`` of it).
    """
    return f'"{_xml_attr(text)}"'
