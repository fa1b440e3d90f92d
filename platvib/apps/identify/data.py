"""Measured modes at several poses: the long-form CSV and its checks.

One row per measured mode at a pose. Columns (header required, names exact):

- one column per arm joint, by name: the pose [rad or m] (rows with equal joint values
  form one pose);
- ``mode``: 1 = the lowest mode at that pose (integer, at most the model's free DOFs);
- ``frequency_hz``: the measured undamped natural frequency [Hz] (the ``|lambda| / 2 pi`` a
  modal fit gives; compared with the model's undamped ``K phi = omega^2 M phi``);
- optional ``std_hz``: its standard deviation [Hz] (default: 0.1 % of the frequency, with
  a warning);
- optional ``damping_ratio`` (on every row) and ``damping_ratio_std``
  (default 10 % of the ratio, with a warning);
- optional ``shape_<dof>`` for any free DOFs (``shape_theta2``, ``shape_z_s``): the measured
  mode shape (real, any scale), to pair measured and model modes by MAC instead of by order;
- optional ``pose``: a label, ignored.

The file is read by the package's strict CSV reader (:mod:`platvib.csvread`: plain decimals
only, no ``nan``). Any other column, a missing joint column, an empty or non-numeric cell,
a negative or zero frequency or a mode number beyond the model's DOFs is a
:class:`~platvib.errors.DataError` naming the file, the line and the column.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from platvib.errors import DataError

__all__ = ["DEFAULT_REL_STD", "ModalData", "read_modal_csv", "write_modal_csv"]

#: Frequency standard deviation assumed when the data give none (relative).
DEFAULT_REL_STD = 1e-3
#: Damping-ratio standard deviation assumed when the data give none (relative).
DEFAULT_DAMPING_REL_STD = 0.1


@dataclass(frozen=True, eq=False)
class ModalData:
    """Measured modes, one entry per measured mode at a pose.

    Attributes:
        joint_names: The arm joints, in the model's order.
        poses: Joint values of the distinct poses, ``(n_poses, n_joints)`` [rad or m].
        pose: Pose index of every measurement, ``(m,)``.
        mode: Mode number (1 = lowest) of every measurement, ``(m,)``.
        frequency_hz: Measured natural frequencies [Hz], ``(m,)``.
        std_hz: Their standard deviations [Hz], ``(m,)``, or None (not given).
        damping_ratio: Measured damping ratios, ``(m,)`` (NaN where not measured), or None.
        damping_std: Their standard deviations, ``(m,)``, or None (not given).
        shape_dofs: DOF names of the measured shape components (may be empty).
        shapes: Measured shapes, ``(m, len(shape_dofs))``, or None.
        source: The file read, for messages.
    """

    joint_names: tuple[str, ...]
    poses: np.ndarray
    pose: np.ndarray
    mode: np.ndarray
    frequency_hz: np.ndarray
    std_hz: np.ndarray | None = None
    damping_ratio: np.ndarray | None = None
    damping_std: np.ndarray | None = None
    shape_dofs: tuple[str, ...] = ()
    shapes: np.ndarray | None = None
    source: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        m = len(self.frequency_hz)
        for name in ("pose", "mode", "std_hz", "damping_ratio", "damping_std"):
            v = getattr(self, name)
            if v is not None and len(v) != m:
                raise DataError(f"{name} has {len(v)} entries, frequency_hz {m}", field=name)
        f = np.asarray(self.frequency_hz, dtype=float)
        if not np.all(np.isfinite(f)) or np.any(f <= 0):
            bad = int(np.argmax(~(np.isfinite(f) & (f > 0))))
            raise DataError(
                f"measurement {bad + 1}: frequency {f[bad]} must be positive and finite",
                file=self.source,
                field="frequency_hz",
            )
        if np.any(f > MAX_FREQUENCY_HZ):  # its residual's square would overflow the fit
            bad = int(np.argmax(f > MAX_FREQUENCY_HZ))
            raise DataError(
                f"measurement {bad + 1}: frequency {f[bad]:.6g} Hz is above"
                f" {MAX_FREQUENCY_HZ:.0e} Hz: not a structural mode",
                file=self.source,
                field="frequency_hz",
            )
        s = None if self.std_hz is None else np.asarray(self.std_hz, dtype=float)
        if s is not None and not np.all(np.isfinite(s) & (s > 0)):
            raise DataError(
                "every std_hz must be positive and finite", file=self.source, field="std_hz"
            )
        keys = list(zip(np.asarray(self.pose).tolist(), np.asarray(self.mode).tolist()))
        if len(set(keys)) != len(keys):
            dup = next(k for k in keys if keys.count(k) > 1)
            raise DataError(
                f"mode {dup[1]} is given twice at pose {dup[0] + 1}", file=self.source, field="mode"
            )

    @property
    def n(self) -> int:
        """Number of measured modes."""
        return len(self.frequency_hz)

    def frequency_std(self) -> np.ndarray:
        """``std_hz``, or the default 0.1 % of each frequency [Hz]."""
        if self.std_hz is not None:
            return np.asarray(self.std_hz, dtype=float)
        return DEFAULT_REL_STD * np.asarray(self.frequency_hz, dtype=float)

    def damping_std_or_default(self) -> np.ndarray | None:
        """``damping_ratio_std``, or 10 % of each measured ratio (None without ratios)."""
        if self.damping_ratio is None:
            return None
        if self.damping_std is not None:
            return np.asarray(self.damping_std, dtype=float)
        return DEFAULT_DAMPING_REL_STD * np.asarray(self.damping_ratio, dtype=float)

    @classmethod
    def from_rows(
        cls,
        joint_names: Sequence[str],
        q: np.ndarray,
        mode: Sequence[int],
        frequency_hz: Sequence[float],
        **kwargs,
    ) -> ModalData:
        """Group per-row joint values ``q`` ``(m, n_joints)`` into poses."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        poses, index = np.unique(q, axis=0, return_inverse=True)
        # keep the poses in the order they first appear
        first = [int(np.flatnonzero(index == i)[0]) for i in range(len(poses))]
        order = np.argsort(first)
        remap = np.empty_like(order)
        remap[order] = np.arange(len(order))
        return cls(
            joint_names=tuple(joint_names),
            poses=poses[order],
            pose=remap[np.asarray(index).ravel()],
            mode=np.asarray(mode, dtype=int),
            frequency_hz=np.asarray(frequency_hz, dtype=float),
            **kwargs,
        )


def read_modal_csv(
    path: str | Path,
    joint_names: Sequence[str],
    free_names: Sequence[str],
) -> ModalData:
    """Read and check the long-form CSV of measured modes (see the module docstring).

    Args:
        path: The CSV file.
        joint_names: The model's arm joints (every one must be a column).
        free_names: The model's free DOFs (mode numbers up to their count; shape columns).

    Raises:
        DataError: a missing or unknown column, a bad cell, a mode beyond the DOFs.
    """
    from platvib.csvread import read_table

    src = str(path)
    n_free = len(free_names)

    def select(header):
        _check_header(list(header), joint_names, free_names, src)
        return [i for i, h in enumerate(header) if h != "pose"]

    table = read_table(path, select)
    names = [table.header[c] for c in table.columns]
    out = {h: table.data[:, j] for j, h in enumerate(names)}
    _check_rows(out, table.lines, n_free, src)
    shape_cols = [h for h in names if h.startswith("shape_")]
    q = np.array([out[j] for j in joint_names]).T
    shapes = np.array([out[c] for c in shape_cols]).T if shape_cols else None
    damp = np.array(out["damping_ratio"]) if "damping_ratio" in out else None
    return ModalData.from_rows(
        joint_names,
        q,
        out["mode"],
        out["frequency_hz"],
        std_hz=np.array(out["std_hz"]) if "std_hz" in out else None,
        damping_ratio=damp,
        damping_std=np.array(out["damping_ratio_std"]) if "damping_ratio_std" in out else None,
        shape_dofs=tuple(c[len("shape_") :] for c in shape_cols),
        shapes=shapes,
        source=src,
    )


#: Column names with a meaning of their own: no joint may take one (or the ``shape_`` prefix).
RESERVED = ("mode", "frequency_hz", "std_hz", "pose", "damping_ratio", "damping_ratio_std")
#: Smallest standard deviation taken as a measurement, relative to the value it is of.
MIN_REL_STD = 1e-12
#: The highest measured frequency taken [Hz] (a GHz is no mode of a machine; past it the
#: fit's squared residuals would overflow).
MAX_FREQUENCY_HZ = 1e9


def _check_header(header, joint_names, free_names, src) -> None:
    clash = [j for j in joint_names if j in RESERVED or j.startswith("shape_")]
    if clash:
        raise DataError(
            f"the model's joint {clash[0]!r} is named like a column of the measured-modes CSV "
            f"({', '.join(RESERVED)}, shape_<dof>): rename the joint in the model",
            file=src,
            field=clash[0],
        )
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise DataError(f"column {dup!r} appears twice", file=src, field=dup)
    known = set(joint_names) | {"mode", "frequency_hz", "std_hz", "pose"}
    known |= {"damping_ratio", "damping_ratio_std"} | {f"shape_{d}" for d in free_names}
    unknown = [h for h in header if h not in known]
    if unknown:
        raise DataError(
            f"unknown column {unknown[0]!r} (joints {', '.join(joint_names)}; mode, "
            f"frequency_hz, std_hz, damping_ratio, damping_ratio_std, pose, shape_<dof> for "
            f"{', '.join(free_names)})",
            file=src,
            field=unknown[0],
        )
    for need in [*joint_names, "mode", "frequency_hz"]:
        if need not in header:
            raise DataError(f"missing column {need!r}", file=src, field=need)
    if "damping_ratio_std" in header and "damping_ratio" not in header:
        raise DataError("damping_ratio_std without damping_ratio", file=src, field="damping_ratio")


def _check_rows(out: dict, lines: np.ndarray, n_free: int, src: str) -> None:
    """Check the values of every row (``lines``: the file line of each row)."""
    if len(lines) == 0:
        raise DataError("needs at least one data row", file=src)

    def fail(mask, text, col):
        i = int(np.argmax(mask))
        raise DataError(f"line {lines[i]}: {text(out[col][i])}", file=src, field=col)

    for col, values in out.items():
        if not np.all(np.isfinite(values)):
            fail(~np.isfinite(values), lambda v: f"{v} is not a finite number", col)
    mode = out["mode"]
    bad = ~((mode == np.round(mode)) & (mode >= 1) & (mode <= n_free))
    if bad.any():
        fail(bad, lambda v: f"mode {v:g} is not one of 1..{n_free} (the model's free DOFs)", "mode")
    for col in ("frequency_hz", "std_hz", "damping_ratio_std"):
        if col in out and (out[col] <= 0).any():
            fail(out[col] <= 0, lambda v: f"{v:g} must be positive", col)
    for col, of in (("std_hz", "frequency_hz"), ("damping_ratio_std", "damping_ratio")):
        if col in out and of in out:
            tiny = out[col] < MIN_REL_STD * out[of]
            if tiny.any():
                fail(
                    tiny,
                    lambda v, of=of: (
                        f"{v:g} is below {MIN_REL_STD:g} of its {of}: not a "
                        "measurement's standard deviation"
                    ),
                    col,
                )
    if "damping_ratio" in out:
        z = out["damping_ratio"]
        if ((z <= 0) | (z >= 1)).any():
            fail(
                (z <= 0) | (z >= 1),
                lambda v: f"damping ratio {v:g} outside (0, 1)",
                "damping_ratio",
            )
    out["mode"] = mode.astype(int)


def write_modal_csv(data: ModalData, path: str | Path) -> None:
    """Write measured modes in the long form :func:`read_modal_csv` reads.

    Args:
        data: The measured modes.
        path: The CSV file to write.
    """
    header = [*data.joint_names, "mode", "frequency_hz"]
    cols = [data.poses[data.pose, j] for j in range(len(data.joint_names))]
    cols += [data.mode, data.frequency_hz]
    for name, values in (
        ("std_hz", data.std_hz),
        ("damping_ratio", data.damping_ratio),
        ("damping_ratio_std", data.damping_std),
    ):
        if values is not None:
            header.append(name)
            cols.append(values)
    if data.shapes is not None:
        header += [f"shape_{d}" for d in data.shape_dofs]
        cols += list(np.asarray(data.shapes).T)
    from platvib.fileio import atomic_write

    with atomic_write(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        n_q = len(data.joint_names)
        for i in range(data.n):
            cells = [_cell(c[i]) for c in cols]
            cells[n_q] = str(int(data.mode[i]))
            w.writerow(cells)


def _cell(v) -> str:
    v = float(v)
    return "" if math.isnan(v) else repr(v)
