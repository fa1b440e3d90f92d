"""Modal analysis of measured records, the front door: ``from platvib.modal import analyse``.

The names a user calls, re-exported from :mod:`platvib.apps.modal` (where they live, with the
rest of the machinery).

- a record: :func:`~platvib.apps.modal.records.read_record` (a CSV, checked) ->
  :class:`~platvib.apps.modal.records.Record`; :func:`~platvib.apps.modal.records.check_record`
  for arrays already in memory
- the analysis: :func:`~platvib.apps.modal.core.analyse` runs a method of
  :data:`~platvib.apps.modal.core.METHODS` (``plscf`` and ``hammer`` input-output, ``ssi-cov``
  and ``ssi-data`` output only) ->
  :class:`~platvib.apps.modal.core.ModalResult` (its
  :class:`~platvib.apps.modal.core.ModalMode` list with standard deviations, the stabilisation
  :class:`~platvib.apps.modal.stabilise.Diagram`, the FRFs)
- the FRF estimators: :func:`~platvib.apps.modal.frf.estimate_frf` (H1, H2 or Hv from
  continuous records) -> :class:`~platvib.apps.modal.frf.FRF`;
  :func:`~platvib.apps.modal.hammer.hammer_spectra` (hit by hit) ->
  :class:`~platvib.apps.modal.hammer.HammerSpectra`
- into the model: :func:`~platvib.apps.modal.pairing.parse_sensor_map`,
  :func:`~platvib.apps.modal.pairing.pair_modes` (by :func:`~platvib.apps.modal.stabilise.mac`)
  -> :class:`~platvib.apps.modal.pairing.Pairing`, and
  :func:`~platvib.apps.modal.pairing.append_identify_rows` (the rows ``platvib identify`` and
  :func:`platvib.identify.read_modal_csv <platvib.apps.identify.data.read_modal_csv>` read)

Importing this module loads numpy and scipy.
"""

from __future__ import annotations

from platvib.apps.modal.core import METHODS, ModalMode, ModalResult, analyse
from platvib.apps.modal.frf import FRF, estimate_frf
from platvib.apps.modal.hammer import HammerSpectra, hammer_spectra
from platvib.apps.modal.pairing import Pairing, append_identify_rows, pair_modes, parse_sensor_map
from platvib.apps.modal.records import Record, check_record, read_record
from platvib.apps.modal.stabilise import Diagram, mac

__all__ = [
    "FRF",
    "METHODS",
    "Diagram",
    "HammerSpectra",
    "ModalMode",
    "ModalResult",
    "Pairing",
    "Record",
    "analyse",
    "append_identify_rows",
    "check_record",
    "estimate_frf",
    "hammer_spectra",
    "mac",
    "pair_modes",
    "parse_sensor_map",
    "read_record",
]
