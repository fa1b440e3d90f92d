"""How this manual reads platvib's docstrings: two rules of the house's docstring style.

1. Vertical bars are magnitudes, not reStructuredText substitutions. platvib's docstrings are
   read in a terminal (``help()``, ``--help``) as much as on this site, and write the
   magnitude of a response as ``|H|`` or ``|ee_z / ground|``. In reStructuredText ``|name|``
   is a substitution reference, and no docstring defines one, so each would be an
   "undefined substitution" error. Every bar outside inline literals and roles is escaped
   before the docstring is parsed; a line that starts and ends with a bar or a plus (a
   table row) is left alone.
2. A data or attribute docstring (``#: ...`` before a constant) is prose. Napoleon reads the
   first line of one as Google's ``type: description``, so ``#: Input names: all wheels in
   phase ...`` would be rendered as of type "Input names" (and a type that names a class
   becomes a cross-reference). Napoleon still reads every function, class and module
   docstring; constants' docstrings pass through it untouched.
"""

from __future__ import annotations

import re

# inline literals, roles (``:func:`x```) and interpreted text, left as they are
_CODE = re.compile(r"``.+?``|:[\w:.-]+:`[^`]*`|`[^`]*`")
_PROSE = {"attribute", "data"}


def escape_bars(line: str) -> str:
    """``line`` with every ``|`` outside code spans escaped (``\\|``)."""
    stripped = line.strip()
    if len(stripped) > 1 and stripped[0] in "|+" and stripped[-1] in "|+":
        return line
    out, last = [], 0
    for match in _CODE.finditer(line):
        out.append(re.sub(r"(?<!\\)\|", r"\\|", line[last : match.start()]))
        out.append(match.group(0))
        last = match.end()
    out.append(re.sub(r"(?<!\\)\|", r"\\|", line[last:]))
    return "".join(out)


def _escape(app, what, name, obj, options, lines):
    lines[:] = [escape_bars(line) for line in lines]


def setup(app):
    from sphinx.ext.napoleon import _process_docstring

    app.setup_extension("sphinx.ext.napoleon")
    for listener in list(app.events.listeners["autodoc-process-docstring"]):
        if listener.handler is _process_docstring:
            app.disconnect(listener.id)

    def napoleon_except_prose(app, what, name, obj, options, lines):
        if what not in _PROSE:
            _process_docstring(app, what, name, obj, options, lines)

    app.connect("autodoc-process-docstring", napoleon_except_prose)
    app.connect("autodoc-process-docstring", _escape, priority=600)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
