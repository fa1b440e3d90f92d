"""Modal analysis of measured records: FRFs, pLSCF (input-output), SSI-cov (output only).

:func:`analyse` runs a method of :data:`METHODS` on records and returns a
:class:`ModalResult` (modes with standard deviations, the stabilisation diagram, the FRFs).
"""

from platvib.apps.modal.core import METHODS, ModalMode, ModalResult, analyse
from platvib.apps.modal.frf import FRF, estimate_frf

__all__ = ["FRF", "METHODS", "ModalMode", "ModalResult", "analyse", "estimate_frf"]
