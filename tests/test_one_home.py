"""One home per rule (issue 23): the damping rule, the first-order form and the peak search.

Each rule lives in one module; this test reads the code of every other module of the package
(comments and strings left out, so a docstring may state the rule) and fails when a copy of
a rule reappears there, naming the file, the line and the home to call instead:

- the damping rule ``c = 2 zeta sqrt(k m)``, its inverse ``zeta = c / (2 sqrt(k m))`` and
  its derivative in the stiffness (``dC/d ln k = c / 2``): :mod:`platvib.model.damping`;
- the first-order form ``A = [[0, I], [-M^-1 K, -M^-1 C]]`` (an identity written into the
  upper-right block): :func:`platvib.analysis.statespace.first_order`;
- a peak search of its own (a golden-section or parabolic-interpolation step):
  :mod:`platvib.analysis.peaks` (a bounded scalar search elsewhere calls
  ``scipy.optimize.minimize_scalar``).

The patterns were checked against the code before the change (``git show main:...`` of
``analysis/batch.py``, ``apps/identify/sensitivity.py``, ``apps/control/workspace.py``,
``apps/estimation/*.py``, ``analysis/conditioning.py``, ``apps/simulate/dynamics.py`` and
``apps/isolation/truepeak.py``): every copy there is found. The planted cases below keep the
checker honest.
"""

from __future__ import annotations

import bisect
import re
from pathlib import Path

import pytest
from _sources import blanked, code_only

PACKAGE = Path(__file__).resolve().parent.parent / "platvib"

#: rule -> (its home, relative to the package; patterns of a copy, matched on code only)
RULES: dict[str, tuple[str, tuple[str, ...]]] = {
    "damping rule": (
        "model/damping.py",
        (
            r"\b2(\.0)?\s*\*[^\n]*\bsqrt\(",  # 2 * zeta * sqrt(k * m), 2.0 * sqrt(...)
            r"/\s*\(\s*2(\.0)?\s*\*[^\n]*\bsqrt\(",  # c / (2 * sqrt(k * m))
            r"=\s*0\.5\s*\*\s*c\b",  # its derivative hard-coded: dC/d ln k = 0.5 * c
        ),
    ),
    "first-order form": (
        "analysis/statespace.py",
        (
            r"\[[^\]\n]*:\s*n\s*,\s*n\s*:[^\]\n]*\]\s*=\s*(np\.)?eye\(",  # a[:n, n:] = eye(n)
            r"np\.block\(\s*\[\s*\[\s*(np\.)?zeros",  # np.block([[zeros, I], [-M^-1 K, ...]])
        ),
    ),
    "peak search": (
        "analysis/peaks.py",
        (
            r"\bsqrt\(\s*5(\.0)?\s*\)",  # the golden ratio of a golden-section search
            r"-\s*0\.5\s*\*\s*\w+\s*/\s*\w+",  # the vertex of a parabolic interpolation
            r"\bdef\s+_?(golden|parabolic)\w*\(",
        ),
    ),
}


def copies(sources: dict[str, str], *, pre_blanked: bool = False) -> list[str]:
    """Every copy of a rule outside its home, as ``"file:line: rule (home): code"``.

    Args:
        sources: Python source by path relative to the package (``"analysis/batch.py"``).
        pre_blanked: The sources are :func:`code_only` already.
    """
    found = []
    for path, source in sorted(sources.items()):
        code = source if pre_blanked else code_only(source)
        starts = [0] + [m.end() for m in re.finditer("\n", code)]
        lines = code.split("\n")
        for rule, (home, _) in RULES.items():
            if path == home:
                continue
            hits = {
                bisect.bisect_right(starts, m.start())
                for p in _COMPILED[rule]
                for m in p.finditer(code)
            }
            for number in sorted(hits):
                found.append(f"{path}:{number}: {rule} (home: {home}): {lines[number - 1].strip()}")
    return found


#: The patterns compiled to match within one line of the whole text (``\s`` not across lines,
#: as on one line at a time).
_COMPILED = {
    rule: [re.compile(p.replace(r"\s", r"[^\S\n]")) for p in patterns]
    for rule, (_, patterns) in RULES.items()
}


def package_sources() -> dict[str, str]:
    """The package's sources, comments and strings blanked, by path relative to it."""
    return {str(p.relative_to(PACKAGE)): blanked(p) for p in PACKAGE.rglob("*.py")}


def test_each_rule_lives_in_its_home_only():
    found = copies(package_sources(), pre_blanked=True)
    assert not found, "copies of a rule outside its home:\n" + "\n".join(found)


def test_every_home_holds_its_rule():
    """The homes are where the rules are (a moved rule must move its entry here too)."""
    sources = package_sources()
    for rule, (home, patterns) in RULES.items():
        code = sources[home]
        assert any(re.search(p, code) for p in patterns), f"{rule} not found in {home}"


@pytest.mark.parametrize(
    ("snippet", "rule"),
    [
        ("c = 2.0 * float(ratio) * np.sqrt(stiffness * mii)\n", "damping rule"),
        ("return 2.0 * math.sqrt(k * m)\n", "damping rule"),
        ("zeta = b / (2 * math.sqrt(k * m))\n", "damping rule"),
        ("dc[:, i, j] = 0.5 * c[:, j]\n", "damping rule"),
        ("a[:n, n:] = np.eye(n)\n", "first-order form"),
        ("a[:, :n, n:] = np.eye(n)\n", "first-order form"),
        ("A[:n, n : 2 * n] = np.eye(n)\n", "first-order form"),
        ("a = np.block([[np.zeros((n, n)), np.eye(n)], [-mk, -mc]])\n", "first-order form"),
        ("_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0\n", "peak search"),
        ("vertex = b - 0.5 * num / den\n", "peak search"),
        ("def _parabolic(f, a, b, c):\n    return b\n", "peak search"),
    ],
)
def test_a_planted_copy_is_found(snippet, rule):
    found = copies({"apps/somewhere.py": snippet})
    assert len(found) == 1 and f" {rule} " in found[0], found


@pytest.mark.parametrize(
    "snippet",
    [
        '"""c = 2 zeta sqrt(k m): the rule, stated in a docstring."""\n',
        "x = 1.0  # a comment may say 2.0 * zeta * sqrt(k * m)\n",
        "fn = math.sqrt(k / m) / (2 * math.pi)\n",  # a natural frequency, not the rule
        "w = math.sqrt(l1 * l2)\n",
        "big[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n] = np.eye(n)\n",
        "res = minimize_scalar(f, bounds=(lo, hi), method='bounded')\n",
    ],
)
def test_what_is_not_a_copy_passes(snippet):
    assert copies({"apps/somewhere.py": snippet}) == []
