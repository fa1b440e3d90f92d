"""A whole record estimated by the EKF, the frequency fit, or both compared (``--method``).

``method="auto"`` (the default of ``platvib estimate``) runs the frequency fit, then the EKF
with the intersample model the frequency fit found in the data, compares them and reports
the frequency fit (the more accurate estimator on a whole record, with its own model checks)
beside the EKF:

- the two agree within their combined uncertainty: the frequency fit is reported, the EKF
  shown beside it;
- they disagree: the frequency fit is reported with a warning that says by how many sigma
  the EKF is off (its intersample model does not fit the record); where the frequency fit's
  own band check found a model error, its std is already widened (see
  :mod:`platvib.apps.estimation.frequency`);
- the frequency fit cannot run (no uniformly sampled run of samples): the EKF alone.

``method="ekf"`` reports the EKF; where the record also allows a frequency fit (with the
hold it finds in the data, whatever the EKF was told), a disagreement beyond 3 sigma widens
the EKF's standard deviations to cover the difference (with a warning).
``method="frequency"`` reports the frequency fit alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from platvib.apps.estimation.batch import estimate
from platvib.apps.estimation.changes import ChangePoint, find_change
from platvib.apps.estimation.data import check_data, clipping_problem, excitation_problem
from platvib.apps.estimation.frequency import FrequencyFit, frequency_fit
from platvib.apps.estimation.observer import ObserverSettings
from platvib.apps.estimation.results import QUANTITIES, EstimationResult
from platvib.errors import ArgumentError, EstimationError, HoldRejectedError

__all__ = ["METHODS", "RecordEstimate", "estimate_record"]

#: Estimators of a whole record.
METHODS = ("auto", "ekf", "frequency")
#: Longest record the automatic method also runs the EKF on (a cross-check) [samples].
AUTO_EKF_MAX = 200_000
_AGREE = 3.0  # sigma
_CHECKED = ("stiffness", "damping", "mass")
_SHORT = {"stiffness": "k", "damping": "b", "mass": "m"}


@dataclass(frozen=True, eq=False)
class RecordEstimate:
    """The estimate of a whole record and how it was chosen.

    Attributes:
        method: The estimator reported (``"frequency"`` or ``"ekf"``).
        values: ``k, b, m, f_n, zeta`` by the names of :data:`QUANTITIES` [SI].
        std: Their standard deviations.
        samples: Samples in the record.
        hold: The intersample model of the reported estimator.
        frequency: The frequency fit, if it ran.
        ekf: The EKF run, if it ran.
        agreement: ``(ekf - frequency) / sqrt(std_ekf^2 + std_frequency^2)`` by name, when
            both ran.
        warnings: What a user must know.
        change_points: Steps of the parameters found in the record (the values reported
            are those after the last).
    """

    method: str
    values: dict
    std: dict
    samples: int
    hold: str
    frequency: FrequencyFit | None = None
    ekf: EstimationResult | None = None
    agreement: dict | None = None
    warnings: tuple[str, ...] = field(default=())
    change_points: tuple[ChangePoint, ...] = field(default=())

    def to_dict(self) -> dict:
        """The JSON document of ``platvib estimate --json`` (the design's keys first)."""
        doc = {name: float(self.values[name]) for name in QUANTITIES}
        doc["std"] = {name: float(self.std[name]) for name in QUANTITIES}
        doc["samples"] = int(self.samples)
        doc["method"] = self.method
        doc["hold"] = self.hold
        methods = {}
        if self.frequency is not None:
            methods["frequency"] = self.frequency.to_dict()
        if self.ekf is not None:
            e = self.ekf.to_dict()
            e["hold"] = self.ekf.hold
            e["gaps"] = int(self.ekf.gaps)
            e["innovation_correlation"] = float(self.ekf.innovation_correlation)
            e["std_widening"] = float(self.ekf.std_widening)
            e["problem"] = self.ekf.final.problem
            e["warnings"] = list(self.ekf.final.warnings)
            methods["ekf"] = e
            doc["nis"] = float(self.ekf.final.nis)
        doc["methods"] = methods
        doc["agreement"] = self.agreement
        doc["warnings"] = list(self.warnings)
        doc["change_points"] = [c.to_dict() for c in self.change_points]
        return doc


def _agreement(ekf: EstimationResult, ff: FrequencyFit) -> dict:
    e = ekf.final
    out = {}
    for name in QUANTITIES:
        s = math.hypot(e.std[name], ff.std[name])
        d = getattr(e, name) - ff.values[name]
        out[name] = float(d / s) if s > 0 else (0.0 if d == 0 else math.inf)
    return out


def _ekf_values(ekf: EstimationResult):
    e = ekf.final
    return {name: float(getattr(e, name)) for name in QUANTITIES}, dict(e.std)


def estimate_record(
    t,
    f,
    y,
    *,
    method: str = "auto",
    hold: str = "auto",
    settings: ObserverSettings | None = None,
    file: str | None = None,
    names=("t", "f", "y"),
) -> RecordEstimate:
    """Estimate k, b, m of a whole record (module docstring for the choice).

    Args:
        t: Sample times [s] (strictly increasing).
        f: Force [N].
        y: Position [m].
        method: One of :data:`METHODS`.
        hold: ``"auto"`` (found by the frequency fit; the EKF's default where there is no
            frequency fit), ``"band-limited"``, ``"zoh"`` or ``"foh"``.
        settings: EKF tuning (its ``hold`` is replaced by the one chosen here).
        file: Data file name, for messages.
        names: Column names, for messages.

    Raises:
        ArgumentError: unknown method or hold.
        DataError: unusable data.
        EstimationError: no trustworthy estimate.
    """
    if method not in METHODS:
        raise ArgumentError(
            f"unknown method {method!r} (choose {', '.join(METHODS)})", field="method"
        )
    t, f, y = check_data(t, f, y, file=file, names=names)
    problem = excitation_problem(t, f, y) or clipping_problem(f, y, names)
    if problem:
        raise EstimationError(problem, file=file)
    settings = settings or ObserverSettings()
    warnings: list[str] = []
    ff, why, ekf_default, change = _fit_record(t, f, y, method, hold, settings, warnings, file)
    changes = () if change is None else (change,)
    if method == "frequency":
        return RecordEstimate(
            "frequency",
            ff.values,
            ff.std,
            t.size,
            ff.hold,
            ff,
            None,
            None,
            tuple(warnings),
            changes,
        )
    ekf_hold = hold
    if hold == "auto":
        ekf_hold = ff.hold if ff is not None else (ekf_default or "auto")
    if ekf_hold == "auto":
        ekf_hold = "band-limited"
    settings = replace(settings, hold=ekf_hold)
    if method == "ekf":
        rec = _ekf_method(t, f, y, settings, ff, why, warnings, file, names)
    else:
        rec = _auto_method(t, f, y, settings, ff, why, warnings, file, names)
    return replace(rec, change_points=changes)


def _fit_record(t, f, y, method, hold, settings, warnings, file):
    """The frequency fit of the record and the change test: ``(ff, why, ekf_default,
    change)`` (``ff`` None with ``why`` where the fit cannot run; ``ekf_default`` the hold
    the record's residuals show). Refuses what no estimator can answer."""
    ff, why, refused, ekf_default = None, None, None, None
    # the EKF's cross-check and its intersample model; for --method ekf the fit finds its
    # own hold in the data, so a hold the user chose is checked, not assumed twice
    ff_hold = "auto" if method == "ekf" else hold
    try:
        ff = frequency_fit(t, f, y, hold=ff_hold, max_relative_std=settings.max_relative_std)
        warnings.extend(ff.warnings)
    except EstimationError as exc:
        # a forced hold the record rejects, in favour of another: the EKF under that hold
        # is not to be trusted either (it would be reported alone, with nothing to check it);
        # a record the 1-DOF model does not fit: the EKF's model is the same one. Unless
        # the misfit is a change of the parameters (tested next), that is a refusal.
        model_error = getattr(exc, "model_error", False)
        if method == "frequency" or model_error or isinstance(exc, HoldRejectedError):
            refused = exc
        why = exc.message
        # the EKF takes over with the hold the record shows (its residuals), not a default
        ekf_default = getattr(exc, "record_hold", None)
    change = _change(t, f, y, hold, settings, warnings)
    if change is not None:  # the values after the change are the record's answer
        ff, why = change.after, None
        warnings.extend(ff.warnings)
    elif refused is not None:
        raise EstimationError(refused.message, file=file) from None
    return ff, why, ekf_default, change


def _value(fit, name: str) -> str:
    return "?" if fit is None else f"{fit.values[name]:.5g}"


def _change(t, f, y, hold, settings, warnings):
    """A step of the parameters in the record (:mod:`.changes`), said in ``warnings``; each
    piece fitted with the hold it shows unless the user forced one."""
    try:
        cp = find_change(t, f, y, hold=hold, max_relative_std=settings.max_relative_std)
    except EstimationError as exc:
        warnings.append(f"a change of the parameters was found but not fitted: {exc.message}")
        return None
    if cp is None:
        return None
    said = ", ".join(
        f"{_SHORT[n]} {_value(cp.before, n)} -> {_value(cp.after, n)}" for n in cp.parameters
    )
    warnings.append(
        f"the parameters change at about t = {cp.time_s:.4g} s (between {cp.window_s[0]:.4g} "
        f"and {cp.window_s[1]:.4g} s): {said}; the values after the change are reported "
        "(before and after in change_points)"
    )
    return cp


def _ekf_method(t, f, y, settings, ff, why, warnings, file, names) -> RecordEstimate:
    """The EKF reported; widened to cover a disagreement with the frequency fit."""
    ekf = estimate(t, f, y, settings, file=file, names=names)
    values, std = _ekf_values(ekf)
    warnings.extend(ekf.final.warnings)
    agreement = None
    if ff is None:
        warnings.append(f"no frequency-domain cross-check of the EKF: {why}")
    else:
        agreement = _agreement(ekf, ff)
        worst = max(abs(agreement[n]) for n in _CHECKED)
        if worst > _AGREE:
            for name in QUANTITIES:
                std[name] = math.hypot(std[name], values[name] - ff.values[name])
            rel = max(std[n] / abs(values[n]) for n in ("stiffness", "mass"))
            if rel > settings.max_relative_std:
                raise EstimationError(
                    f"the EKF ({settings.hold} hold) disagrees with the frequency fit of the "
                    f"same record by {worst:.3g} sigma (relative std {100 * rel:.3g} % once "
                    f"widened to cover it, limit {100 * settings.max_relative_std:g} %): its "
                    "intersample model does not fit the record; use method='frequency' or "
                    "another hold",
                    file=file,
                )
            warnings.append(
                f"the EKF ({settings.hold} hold) disagrees with the frequency fit of the same "
                f"record by {worst:.3g} sigma: its std widened to cover the difference "
                "(its intersample model does not fit the record; use method='frequency')"
            )
    return RecordEstimate(
        "ekf", values, std, t.size, settings.hold, ff, ekf, agreement, tuple(warnings)
    )


def _auto_method(t, f, y, settings, ff, why, warnings, file, names) -> RecordEstimate:
    """The frequency fit reported, the EKF beside it (or alone if there is no fit)."""
    if ff is None:
        warnings.append(f"frequency fit not possible ({why}): the EKF alone is reported")
        ekf = estimate(t, f, y, settings, file=file, names=names)
        values, std = _ekf_values(ekf)
        return RecordEstimate(
            "ekf", values, std, t.size, settings.hold, None, ekf, None, tuple(warnings)
        )
    if t.size > AUTO_EKF_MAX:
        warnings.append(
            f"EKF cross-check skipped: {t.size} samples is more than {AUTO_EKF_MAX} (run "
            "method='ekf' for it)"
        )
        return RecordEstimate(
            "frequency", ff.values, ff.std, t.size, ff.hold, ff, None, None, tuple(warnings)
        )
    try:
        ekf = estimate(t, f, y, settings, file=file, names=names, check=False)
    except EstimationError as exc:
        warnings.append(f"EKF: {exc.message}")
        ekf = None
    agreement = None
    if ekf is not None:
        if ekf.final.problem:
            warnings.append(f"EKF: {ekf.final.problem}")
        warnings.extend(f"EKF: {w}" for w in ekf.final.warnings)
        agreement = _agreement(ekf, ff)
        worst = max(abs(agreement[n]) for n in _CHECKED)
        if worst > _AGREE:
            warnings.append(
                f"the EKF ({settings.hold} hold) disagrees with the frequency fit by "
                f"{worst:.3g} sigma; the frequency fit (checked across its band) is reported"
            )
    return RecordEstimate(
        "frequency", ff.values, ff.std, t.size, ff.hold, ff, ekf, agreement, tuple(warnings)
    )
