"""The true maximum of ``|H|`` over a band, refined from a grid with the model itself.

The search lives in :mod:`platvib.analysis.peaks` (:func:`~platvib.analysis.peaks.refine_peaks`,
one home for every peak search); this module keeps the names the isolator design has always
imported from here.
"""

from __future__ import annotations

from platvib.analysis.peaks import PeakSet, refine_peaks

__all__ = ["PeakSet", "refine_peaks"]
