"""The batch engine's per-configuration path: rows the stacked modal pipeline does not cover.

A rocking heave-pitch-roll platform (block springs of the mounts and tyres, an input per
wheel), and on any model the rows whose spectrum is too wide for one direct solve
(:func:`platvib.analysis.conditioning.wide_rows`), go one configuration at a time through
:func:`platvib.analysis.linear.linearize`, with the same columns as the stacked path:
:func:`platvib.analysis.modes.modes` for the modal columns,
:func:`platvib.analysis.peaks.true_peak` for ``peak_ee_z`` and
:func:`platvib.analysis.modes.static_sag` for ``sag_m``. The engine object passed in is a
:class:`platvib.analysis.batch.BatchEngine` (its spec, names and band).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes, static_sag
from platvib.analysis.peaks import true_peak
from platvib.errors import UnstableError

__all__ = ["fallback_evaluate"]


def fallback_evaluate(engine, q: np.ndarray, fields: Sequence[str]) -> dict[str, np.ndarray]:
    """Every chosen column of N configurations, one linearisation per row.

    Args:
        engine: The :class:`platvib.analysis.batch.BatchEngine`.
        q: Arm joint values, ``(N, n_joints)`` [rad or m].
        fields: Field groups (see :data:`platvib.analysis.batch.FIELDS`).

    Returns:
        Columns by name, as :meth:`platvib.analysis.batch.BatchEngine.evaluate`.
    """
    out = {name: np.full(q.shape[0], np.nan) for name in engine.columns(fields)}
    modal = any(f in fields for f in ("f", "zeta", "mass", "peak"))
    band = (float(engine.frequency_hz[0]), float(engine.frequency_hz[-1]))
    for row, qi in enumerate(q):
        for i, name in enumerate(engine.joint_names):
            out[name][row] = qi[i]
        lin = linearize(engine.spec, list(qi))
        if "sag" in fields:
            out["sag_m"][row] = float(np.linalg.norm(static_sag(lin)))
        if not modal:
            continue
        try:
            res = modes(lin)  # raises on an unstable configuration, like the batch path
        except UnstableError:
            continue
        _modal_row(out, row, res, fields)
        if "peak" in fields:
            peak = true_peak(lin, "ee_z", *band)
            out["peak_ee_z"][row] = peak.magnitude
            out["peak_ee_z_hz"][row] = peak.frequency_hz
            out["peak_ee_z_at_edge"][row] = float(peak.at_band_edge)
    return out


def _modal_row(out: dict, row: int, res, fields: Sequence[str]) -> None:
    """Write the modal columns of one configuration."""
    n = res.natural_frequencies_hz.size
    for r in range(n):
        if "f" in fields:
            out[f"f{r + 1}_hz"][row] = res.natural_frequencies_hz[r]
        if "zeta" in fields:
            out[f"zeta{r + 1}"][row] = res.damping_ratios[r]
        if "mass" in fields:
            out[f"mass_frac{r + 1}"][row] = res.effective_mass_fraction[r]
