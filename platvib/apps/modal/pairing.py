"""Measured modes into the model: pairing by MAC and the rows ``platvib identify`` reads.

A sensor map names, for each measured channel, a model output (a free DOF such as
``theta3`` or ``z_s``, or ``ee_x``/``ee_y``/``ee_z``; :meth:`LinearModel.output_map`). The
model's undamped shapes at those outputs (``E phi``) are compared with the measured shapes
by MAC, and each measured mode is paired with a distinct model mode by the assignment that
maximises the summed MAC (``scipy.optimize.linear_sum_assignment``). The rows written for
:func:`platvib.apps.identify.data.read_modal_csv` carry the pose, the model's mode number,
the frequency and its standard deviation, the damping ratio and its standard deviation.
"""

from __future__ import annotations

import csv
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from platvib.apps.modal.stabilise import mac
from platvib.errors import ArgumentError, DataError

__all__ = ["Pairing", "append_identify_rows", "pair_modes", "parse_sensor_map"]


def parse_sensor_map(text: str, channels) -> dict[str, str]:
    """``a1=ee_z,a2=theta3`` as ``{channel: model output}`` (every channel must be known).

    Args:
        text: The ``--sensors`` value.
        channels: The measured output channels.
    """
    out: dict[str, str] = {}
    for item in [p.strip() for p in text.split(",") if p.strip()]:
        if "=" not in item:
            raise ArgumentError(f"expected CHANNEL=OUTPUT, got {item!r}", field="sensors")
        ch, name = (s.strip() for s in item.split("=", 1))
        if ch not in channels:
            raise ArgumentError(
                f"{ch!r} is not a measured output (outputs: {', '.join(channels)})",
                field="sensors",
            )
        if ch in out:
            raise ArgumentError(f"channel {ch!r} is mapped twice", field="sensors")
        out[ch] = name
    if len(out) < 2:
        raise ArgumentError("map at least two channels to pair shapes by MAC", field="sensors")
    return out


@dataclass(frozen=True)
class Pairing:
    """Measured mode ``k`` is model mode ``model_mode[k]`` (1-based) with ``mac[k]``."""

    model_mode: tuple[int, ...]
    model_frequency_hz: tuple[float, ...]
    mac: tuple[float, ...]


def pair_modes(modes, output_names, sensor_map: dict[str, str], lin) -> Pairing:
    """Pair measured modes with the model's by MAC at the sensors.

    Args:
        modes: The measured :class:`~platvib.apps.modal.core.ModalMode` list.
        output_names: The measured channels, in the order of the shapes.
        sensor_map: ``{channel: model output}``.
        lin: The model's :class:`~platvib.analysis.linear.LinearModel` at the record's pose.
    """
    from platvib.analysis.modes import modes as model_modes

    chans = [c for c in output_names if c in sensor_map]
    idx = [list(output_names).index(c) for c in chans]
    E, _ = lin.output_map([sensor_map[c] for c in chans])
    mm = model_modes(lin)
    phi = E @ mm.shapes  # (n_sensors, n_model_modes)
    if not modes:
        return Pairing((), (), ())
    if len(modes) > phi.shape[1]:
        raise DataError(f"{len(modes)} measured modes but the model has {phi.shape[1]}")
    macs = np.array([[mac(m.shape[idx], phi[:, j]) for j in range(phi.shape[1])] for m in modes])
    rows, cols = linear_sum_assignment(-macs)
    order = np.argsort(rows)
    cols = cols[order]
    f_model = mm.omega / (2 * np.pi)
    return Pairing(
        tuple(int(c) + 1 for c in cols),
        tuple(float(f_model[c]) for c in cols),
        tuple(float(macs[r, c]) for r, c in zip(range(len(modes)), cols)),
    )


def append_identify_rows(path, joint_names, q, modes, pairing: Pairing) -> int:
    """Append the measured modes as rows of the CSV ``platvib identify`` reads.

    An existing file keeps its rows; its header must be the one written here. The file is
    replaced atomically (a temporary beside it, then a rename).

    Args:
        path: The CSV file (created if missing).
        joint_names: The model's arm joints.
        q: The pose [rad or m], one per joint.
        modes: The measured modes.
        pairing: Their model mode numbers.

    Returns:
        The number of rows appended.
    """
    path = Path(path)
    header = [*joint_names, "mode", "frequency_hz", "std_hz", "damping_ratio", "damping_ratio_std"]
    old: list[list[str]] = []
    if path.exists():
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = [r for r in csv.reader(fh) if r]
        if rows:
            if [h.strip() for h in rows[0]] != header:
                raise DataError(
                    f"its header {','.join(rows[0])} is not {','.join(header)}: write to a "
                    "new file",
                    file=str(path),
                )
            old = rows[1:]
    n_q = len(joint_names)
    for row in old:
        try:
            same = np.allclose(
                [float(v) for v in row[:n_q]], np.asarray(q, float), rtol=0, atol=1e-12
            )
        except ValueError:
            continue
        if same and int(float(row[n_q])) in pairing.model_mode:
            raise DataError(
                f"already holds mode {int(float(row[n_q]))} at this pose: identify takes one "
                "row per mode and pose (write another file, or remove those rows)",
                file=str(path),
            )
    new = [
        [
            *(repr(float(v)) for v in q),
            str(k),
            repr(m.frequency_hz),
            repr(m.frequency_std_hz),
            repr(m.damping_ratio),
            repr(m.damping_ratio_std),
        ]
        for m, k in zip(modes, pairing.model_mode)
    ]
    fd, tmp = tempfile.mkstemp(dir=path.parent or ".", prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(old + new)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return len(new)
