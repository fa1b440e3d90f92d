"""What a user reads of a fit or a design: JSON documents, text tables, the updated file.

The updated model file is the original text with only the updated values replaced (comments
and layout kept), and it is read back and checked before it is kept.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from platvib.apps.identify.design import DesignResult
from platvib.apps.identify.fit import FitResult
from platvib.errors import SpecError

__all__ = [
    "design_summary",
    "fit_summary",
    "format_design",
    "format_fit",
    "write_updated_model",
]


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(float(v)) else None


def fit_summary(res: FitResult) -> dict:
    """The JSON document of ``platvib identify --json``.

    ``parameters`` holds the value the updated model takes (fitted where identifiable, the
    model's where not), ``std`` its standard deviation (null where not identifiable);
    ``fitted`` and ``fitted_std`` hold the fit's numbers for every parameter. ``chi2`` and
    ``residual_rms_hz`` are the fit's (every parameter at its fitted value);
    ``updated_chi2``, ``updated_residual_rms_hz`` and each mode's ``updated_hz`` are those of
    the model ``parameters`` describes (the one ``-o`` writes): equal when every parameter
    is identifiable.

    Args:
        res: The fit.
    """
    names = res.names
    d = res.data
    per_mode = [
        {
            "pose": int(d.pose[i]) + 1,
            "mode": int(d.mode[i]),
            "model_mode": int(res.index[i]) + 1,
            "measured_hz": float(d.frequency_hz[i]),
            "std_hz": float(res.data.frequency_std()[i]),
            "before_hz": float(res.before_hz[i]),
            "after_hz": float(res.after_hz[i]),
            "residual_hz": float(res.residual_hz[i]),
            "measured_damping_ratio": None if d.damping_ratio is None else _num(d.damping_ratio[i]),
            "damping_ratio_after": _num(res.damping_after[i]),
            "updated_hz": float(_upd_after(res)[i]),
            "updated_damping_ratio": _num(_upd_damp(res)[i]),
        }
        for i in range(d.n)
    ]
    updated = res.updated_values()
    return {
        "model": res.spec.name,
        "variant": res.spec.variant,
        "gravity": res.spec.gravity > 0,
        "data": d.source,
        "parameters": updated,
        "std": {n: (_num(s) if ok else None) for n, s, ok in zip(names, res.std, res.identifiable)},
        "identifiable": {n: bool(ok) for n, ok in zip(names, res.identifiable)},
        "initial": {p.name: p.value for p in res.params},
        "fitted": {n: float(v) for n, v in zip(names, res.values)},
        "fitted_std": {n: _num(s) for n, s in zip(names, res.std)},
        "relative_std": {n: _num(s) for n, s in zip(names, res.rel_std)},
        "max_relative_std": res.max_rel_std,
        "identifiability_limits": {
            "stiffness_relative_std": res.limits.stiffness_rel,
            "damping_ratio_std": res.limits.zeta_abs,
            "damping_relative_std": res.limits.damping_rel,
        },
        "singular_values": res.singular_values.tolist(),
        "residual_rms_hz": res.residual_rms_hz,
        "residual_rms_before_hz": float(np.sqrt(np.mean((res.before_hz - d.frequency_hz) ** 2))),
        "chi2": res.chi2,
        "updated_chi2": _num(_upd_chi2(res)),
        "updated_residual_rms_hz": res.updated_residual_rms_hz,
        "dof": res.dof,
        "std_scale": res.scale,
        "poses": d.poses.tolist(),
        "modes": per_mode,
        "warnings": list(res.warnings),
    }


def _upd_after(res: FitResult) -> np.ndarray:
    return res.after_hz if res.updated_after_hz is None else res.updated_after_hz


def _upd_damp(res: FitResult) -> np.ndarray:
    return res.damping_after if res.updated_damping_after is None else res.updated_damping_after


def _upd_chi2(res: FitResult) -> float:
    return res.chi2 if not math.isfinite(res.updated_chi2) else res.updated_chi2


def format_fit(res: FitResult) -> str:
    """A readable report of a fit.

    Args:
        res: The fit.
    """
    lines = [
        f"model {res.spec.name} ({res.spec.variant}, gravity "
        f"{'on' if res.spec.gravity > 0 else 'off'}): {res.data.n} measured modes at "
        f"{len(res.data.poses)} poses, {len(res.params)} parameters",
        f"{'parameter':<22} {'model':>12} {'updated':>12} {'std':>11} {'rel':>8}  identifiable",
    ]
    for p, v, s, rel, ok in zip(res.params, res.values, res.std, res.rel_std, res.identifiable):
        if ok:
            lines.append(f"{p.name:<22} {p.value:12.6g} {v:12.6g} {s:11.3g} {100 * rel:7.3f}%  yes")
        else:
            why = (
                "unbounded"
                if not math.isfinite(rel)
                else f"fitted {v:.4g} +- {s:.3g}, rel std {100 * rel:.3g} %"
            )
            lines.append(
                f"{p.name:<22} {p.value:12.6g} {'(kept)':>12} {'':>11} {'':>8}  no ({why})"
            )
    rms0 = float(np.sqrt(np.mean((res.before_hz - res.data.frequency_hz) ** 2)))
    if res.identifiable.all():
        lines.append(
            f"residual RMS {rms0:.4g} Hz before, {res.residual_rms_hz:.4g} Hz after; "
            f"chi2 = {res.chi2:.4g} for {res.dof} degrees of freedom"
        )
    else:
        lines.append(
            f"residual RMS {rms0:.4g} Hz before, {res.updated_residual_rms_hz:.4g} Hz with the "
            f"updated model (kept parameters at their model values), chi2 = "
            f"{_upd_chi2(res):.4g}; the fit with every parameter free: "
            f"{res.residual_rms_hz:.4g} Hz, chi2 = {res.chi2:.4g} for {res.dof} degrees of "
            "freedom"
        )
    lines.append(f"(identifiable: {res.limits.describe()})")
    lines += [f"warning: {w}" for w in res.warnings]
    return "\n".join(lines)


def design_summary(res: DesignResult) -> dict:
    """The JSON document of ``platvib identify --design N --json``.

    Args:
        res: The design.
    """
    names = [p.name for p in res.params]
    return {
        "model": res.spec.name,
        "variant": res.spec.variant,
        "joint_names": list(res.spec.joint_names),
        "poses": res.poses.tolist(),
        "d_criterion": _num(res.d_criterion),
        "random_median_d": _num(res.random_median_d),
        "random_sets": len(res.random_d),
        "candidates": len(res.candidates),
        "modes": res.n_modes,
        "relative_noise": res.rel_noise,
        "feasibility": res.feasibility,
        "expected_std": {n: _num(s) for n, s in zip(names, res.expected_std)},
        "expected_relative_std": {n: _num(s) for n, s in zip(names, res.expected_rel_std)},
        "warnings": list(res.warnings),
    }


def format_design(res: DesignResult) -> str:
    """A readable report of a design.

    Args:
        res: The design.
    """
    lines = [
        f"{len(res.poses)} poses from {len(res.candidates)} candidates, first {res.n_modes} "
        f"modes, frequency std {100 * res.rel_noise:g} %",
        "pose  " + " ".join(f"{j:>9}" for j in res.spec.joint_names),
    ]
    for i, q in enumerate(res.poses):
        lines.append(f"{i + 1:>4}  " + " ".join(f"{v:9.4f}" for v in q))
    lines.append(
        f"D-criterion (log det Fisher information) {res.d_criterion:.4g}; median of "
        f"{len(res.random_d)} random {len(res.poses)}-pose sets {res.random_median_d:.4g}"
    )
    lines.append(f"{'parameter':<22} {'expected std':>13} {'relative':>10}")
    for p, s, rel in zip(res.params, res.expected_std, res.expected_rel_std):
        lines.append(f"{p.name:<22} {s:13.4g} {100 * rel:9.3g}%")
    screened = res.feasibility
    if screened:
        lines.append(
            f"candidates: {screened['feasible']} feasible of {screened['drawn']} (links above "
            "the floor, out of the platform and of each other, in range)"
        )
        lines += [f"note: {n}" for n in screened.get("notes", [])]
    lines += [f"warning: {w}" for w in res.warnings]
    return "\n".join(lines)


# --------------------------------------------------------------------------- the updated file

_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\"]+)\s*\]\]?\s*(#.*)?$")


def _sections(lines: list[str]) -> list[tuple[str, int, int]]:
    """(table name, first line, end line) of every table; ``links#i`` for the i-th link."""
    out, name, start, n_links = [], "", 0, 0
    for i, line in enumerate(lines):
        m = _HEADER.match(line)
        if m:
            out.append((name, start, i))
            name = m.group(2)
            if m.group(1) == "[[" and name == "links":
                name = f"links#{n_links}"
                n_links += 1
            start = i + 1
    out.append((name, start, len(lines)))
    return out


def _set_key(lines: list[str], table: str, key: str, text: str, *, insert: bool = False) -> None:
    pattern = re.compile(rf"^(\s*){re.escape(key)}\s*=\s*([^#]*?)(\s*#.*)?$")
    for name, start, end in _sections(lines):
        if name != table:
            continue
        for i in range(start, end):
            m = pattern.match(lines[i])
            if m:
                lines[i] = f"{m.group(1)}{key} = {text}{m.group(3) or ''}"
                return
        if insert:
            lines.insert(start, f"{key} = {text}")
            return
    raise SpecError(f"cannot find {key} in [{table}] to update", field=f"{table}.{key}")


def _edit(text: str, spec, changes: dict[str, dict[str, float]]) -> str:
    lines = text.splitlines()
    iso = changes.pop("isolator", {})
    for kind, value in iso.items():
        _set_key(lines, "isolator", kind, repr(value))
    if spec.arm is None:
        for i, link in enumerate(spec.links):
            for kind, value in changes.get(link.name, {}).items():
                _set_key(lines, f"links#{i}", kind, repr(value))
    else:
        kinds = {k for ch in changes.values() for k in ch}
        tables = {name for name, _, _ in _sections(lines)}
        for kind in kinds:
            if f"arm.{kind}" in tables:
                for joint, ch in changes.items():
                    if kind in ch:
                        _set_key(lines, f"arm.{kind}", joint, repr(ch[kind]), insert=True)
            else:  # a scalar or an inline table: write every joint's value inline
                values = {j.name: getattr(j, kind) for j in spec.joints}
                values.update({j: ch[kind] for j, ch in changes.items() if kind in ch})
                body = ", ".join(f'"{j}" = {v!r}' for j, v in values.items())
                _set_key(lines, "arm", kind, f"{{ {body} }}")
    return "\n".join(lines) + "\n"


def write_updated_model(res: FitResult, path: str | Path) -> dict[str, float]:
    """Write the model file with the identifiable parameters updated.

    The original file's text is kept, with only the updated values replaced; the result is
    read back and compared before it is kept.

    Args:
        res: The fit.
        path: The new model file.

    Returns:
        The values written, by parameter name.

    Raises:
        SpecError: the model was not read from a file, or its layout is not one this writer
            can edit (the message says which key).
    """
    from platvib.model.spec import load_model, resolve_model_path

    spec = res.spec
    if spec.source is None:
        raise SpecError("the model was not read from a file: nothing to update", field="-o")
    src = resolve_model_path(spec.source)
    written = {p.name: float(v) for p, v, ok in zip(res.params, res.values, res.identifiable) if ok}
    changes: dict[str, dict[str, float]] = {}
    for p in res.params:
        if p.name in written:
            changes.setdefault(p.owner, {})[p.kind] = written[p.name]
    text = _edit(src.read_text(), spec, changes)
    from platvib.fileio import atomic_write

    # an exclusive temporary with an unguessable name (a planted symlink is never followed),
    # read back before it replaces the target; removed on any failure
    with atomic_write(path, "w", field="-o") as fh:
        fh.write(text)
        fh.flush()
        back = load_model(fh.path)
        _check_written(back, res, written)
    return written


def _check_written(back, res: FitResult, written: dict[str, float]) -> None:
    for p in res.params:
        obj = (
            back.isolator
            if p.owner == "isolator"
            else next(j for j in back.joints if j.name == p.owner)
        )
        want = written.get(p.name, p.value)
        got = getattr(obj, p.kind)
        if got is None or abs(got - want) > 1e-12 * abs(want):
            raise SpecError(
                f"internal: the written file gives {p.name} = {got}, not {want}", field="-o"
            )
