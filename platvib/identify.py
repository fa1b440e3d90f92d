"""Model updating from measured modes, the front door: ``from platvib.identify import fit``.

The names a user calls, re-exported from :mod:`platvib.apps.identify` (where they live).
"""

from __future__ import annotations

from platvib.apps.identify import (
    ModalData,
    design,
    fit,
    read_modal_csv,
    select_parameters,
    simulate_modes,
    updated_spec,
    write_modal_csv,
)
from platvib.apps.identify.report import format_design, format_fit

__all__ = [
    "ModalData",
    "design",
    "fit",
    "format_design",
    "format_fit",
    "read_modal_csv",
    "select_parameters",
    "simulate_modes",
    "updated_spec",
    "write_modal_csv",
]
